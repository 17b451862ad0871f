"""benchmarks/scale.py builds its large samples by tiling a packing: every copy is the packing,
every second one along an axis mirrored, so that each face sphere meets its own mirror image."""

import argparse
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from granulab.io.packing import read_packing, write_packing
from tests.helpers import lattice_packing

BENCHMARK = Path(__file__).resolve().parents[2] / "benchmarks" / "scale.py"


def _scale_module():
    spec = importlib.util.spec_from_file_location("scale_benchmark", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_tiles_are_the_packing_and_its_mirror_images(tmp_path):
    scale = _scale_module()
    pos, radii, lo, hi = lattice_packing(3, 4, 5, overlap=0.004, seed=3)
    source = tmp_path / "packing.txt"
    write_packing(source, pos, radii, lo, hi)
    p = read_packing(source)
    size = np.asarray(p.hi) - np.asarray(p.lo)
    n = scale.tiled_packing(str(source), (2, 1, 3), str(tmp_path / "tiled.txt"))
    tiled = read_packing(tmp_path / "tiled.txt")
    assert n == tiled.count == 6 * p.count
    assert np.allclose(tiled.lo, p.lo) and np.allclose(tiled.hi, np.asarray(p.lo) + size * (2, 1, 3))
    assert np.allclose(np.sort(tiled.radii), np.sort(np.tile(p.radii, 6)))
    first = tiled.positions[:p.count]  # copy (0, 0, 0) is the packing itself
    assert np.allclose(first, p.positions)
    # copy (1, 0, 0), next along x, is the packing mirrored across its x+ face
    second = tiled.positions[3 * p.count:4 * p.count]
    mirror = p.positions.copy()
    mirror[:, 0] = 2 * p.hi[0] - mirror[:, 0]
    assert np.allclose(second, mirror)
    # the spheres of two copies overlap no deeper than twice the deepest overlap with a wall
    wall = np.max(np.maximum(p.radii[:, None] - (p.positions - p.lo), p.radii[:, None] - (p.hi - p.positions)))
    a, b = tiled.positions[:p.count], tiled.positions[3 * p.count:4 * p.count]
    gap = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2) - (p.radii[:, None] + p.radii[None, :])
    assert -gap.min() <= 2 * wall * (1 + 1e-9)


@pytest.mark.parametrize("text, counts", [("5", (5, 5, 5)), ("2x2x3", (2, 2, 3))])
def test_tile_counts_are_read_as_written(text, counts):
    assert _scale_module().parse_tiles(text) == counts


@pytest.mark.parametrize("text", ["0", "2x2", "ax2x2", "2x-1x2"])
def test_bad_tile_counts_are_refused(text):
    with pytest.raises(argparse.ArgumentTypeError, match="--tiles"):
        _scale_module().parse_tiles(text)
