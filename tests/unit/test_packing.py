"""Packing files: exact round trip and clear errors naming the file and line."""

import numpy as np
import pytest

from granulab.errors import SpecError
from granulab.io.packing import read_packing, write_packing


def test_round_trip_bit_for_bit(tmp_path):
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1.0, 1.0, (57, 3)) * np.array([1e-3, 1.0, 123.456])
    radii = rng.uniform(1e-4, 2e-3, 57)
    radii[0] = 0.1 + 0.2  # not exactly representable in few digits
    lo, hi = np.array([-1.0, -1.0, -200.0]) / 3, np.array([1e-3, 1.0, 123.456]) * 1.1
    path = tmp_path / "p.txt"
    write_packing(path, pos, radii, lo, hi)
    p = read_packing(path)
    assert np.array_equal(p.positions, pos) and np.array_equal(p.radii, radii)
    assert np.array_equal(p.lo, lo) and np.array_equal(p.hi, hi)
    assert p.count == 57
    assert p.porosity() == pytest.approx(1 - np.sum(4 / 3 * np.pi * radii ** 3) / np.prod(hi - lo), rel=1e-12)


def test_comments_and_blank_lines_ignored(tmp_path):
    path = tmp_path / "p.txt"
    path.write_text("# a comment\n# box 0 0 0 1 1 1\n\n0.5 0.5 0.5 0.1\n  # another\n0.2 0.2 0.2 0.05\n")
    p = read_packing(path)
    assert p.count == 2 and np.array_equal(p.radii, [0.1, 0.05])


@pytest.mark.parametrize("text, line, words", [
    ("# box 0 0 0 1 1 1\n0.5 0.5 0.5\n", 2, ["4 numbers", "got 3"]),
    ("# box 0 0 0 1 1 1\n0.5 0.5 0.5 0.1\n0.5 0.5 0.5 0.1 7\n", 3, ["got 5"]),
    ("# box 0 0 0 1 1 1\n0.5 abc 0.5 0.1\n", 2, ["decimal numbers", "abc"]),
    ("# box 0 0 0 1 1 1\n\n0.5 0.5 0.5 0\n", 3, ["r > 0"]),
    ("# box 0 0 0 1 1 1\n0.5 0.5 0.5 -0.1\n", 2, ["r > 0"]),
    ("# box 0 0 0 1 1 1\n0.5 0.5 nan 0.1\n", 2, ["finite"]),
    ("# box 0 0 0 1 1\n0.5 0.5 0.5 0.1\n", 1, ["6 numbers"]),
])
def test_malformed_line_names_file_and_line(tmp_path, text, line, words):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        read_packing(path)
    msg = str(info.value)
    assert f"{path}:{line}" in msg
    for w in words:
        assert w in msg


@pytest.mark.parametrize("text, words", [
    ("0.5 0.5 0.5 0.1\n", ["# box"]),
    ("# box 0 0 0 1 1 1\n", ["no spheres"]),
    ("# box 0 0 0 1 0 1\n0.5 0.5 0.5 0.1\n", ["box", "max corner"]),
])
def test_malformed_file_names_file(tmp_path, text, words):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        read_packing(path)
    assert str(path) in str(info.value)
    for w in words:
        assert w in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(SpecError, match="nothere.txt"):
        read_packing(tmp_path / "nothere.txt")
