"""The animation of the field pictures: GIF or MP4 (output.animation), and the key's validation."""

import numpy as np
import pytest

from granulab.analysis.snapshot import Snapshot
from granulab.config import run_spec
from granulab.errors import SpecError
from granulab.io import field_plots


def tiny_series(n=3):
    rng = np.random.default_rng(0)
    pos = rng.uniform(0, 0.05, (40, 3))
    snaps = [Snapshot(sphere_pos=pos, sphere_radius=np.full(40, 0.003), wall_pos=np.array([0, 0.05, 0, 0.05, 0, 0.05]),
                      axial_strain=0.0025 * k) for k in range(n)]
    fields = [{"shear_strain_increment": rng.uniform(0, 1, 40)} for _ in range(n)]
    masks = [np.ones(40, dtype=bool)] * n
    return snaps, fields, masks, [[] for _ in range(n)]


def test_mp4_is_written_and_is_an_mp4(tmp_path):
    if field_plots.ffmpeg_path() is None:
        pytest.skip("no ffmpeg (pip install imageio-ffmpeg)")
    path = field_plots.animate(*tiny_series(), tmp_path / "a.mp4")
    head = path.read_bytes()[:12]
    assert head[4:8] == b"ftyp"  # an ISO base media file: the ftyp box comes first
    assert path.stat().st_size > 1000
    try:
        import imageio_ffmpeg
    except ImportError:
        return
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))  # ffmpeg decodes it: one frame per increment
    assert frames == 2


def test_gif_is_written(tmp_path):
    path = field_plots.animate(*tiny_series(), tmp_path / "a.gif")
    assert path.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_mp4_without_ffmpeg_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(field_plots, "ffmpeg_path", lambda: None)
    with pytest.raises(SpecError, match="output.animation = 'mp4' is invalid: an ffmpeg binary"):
        field_plots.animate(*tiny_series(), tmp_path / "a.mp4")
    assert not (tmp_path / "a.mp4").exists()


def test_animation_key_is_validated():
    base = {"sample": {"file": "s.h5"}}
    assert run_spec(base).output.animation == "gif"
    assert run_spec({**base, "output": {"animation": "mp4"}}).output.animation == "mp4"
    with pytest.raises(SpecError) as err:
        run_spec({**base, "output": {"animation": "avi"}})
    assert str(err.value) == "output.animation = 'avi' is invalid: Input should be 'gif', 'mp4' or 'none'"
    with pytest.raises(SpecError, match="output.porosity_cells"):
        run_spec({**base, "output": {"porosity_cells": [4, 0, 8]}})
    assert run_spec({**base, "output": {"porosity_cells": [4, 2, 8]}}).output.porosity_cells == (4, 2, 8)
