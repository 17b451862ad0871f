"""validation/deformed_sample_picture.py: the displacement's colour range comes from the data."""

import importlib.util
from pathlib import Path

import h5py
import matplotlib.pyplot as plt
import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "validation" / "deformed_sample_picture.py"


@pytest.fixture(scope="module")
def picture():
    spec = importlib.util.spec_from_file_location("deformed_sample_picture", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def snapshots_folder(folder: Path, moved_mm: np.ndarray) -> Path:
    """A results folder whose snapshots.h5 has two snapshots: spheres on a plane y = 0.01 m, then
    the same spheres each moved along x by ``moved_mm`` [mm]."""
    n = len(moved_mm)
    pos = np.stack([np.linspace(0.002, 0.028, n), np.full(n, 0.01), np.linspace(0.002, 0.058, n)], axis=1)
    folder.mkdir(parents=True)
    with h5py.File(folder / "snapshots.h5", "w") as f:
        for k, p in enumerate((pos, pos + np.outer(moved_mm / 1000.0, [1.0, 0.0, 0.0]))):
            g = f.create_group(f"{k:05d}")
            g.attrs.update(step=100 * k, time=0.01 * k, axial_strain=0.01 * k)
            g["sphere_pos"], g["sphere_radius"] = p, np.full(n, 0.001)
            g["wall_pos"] = np.array([0.0, 0.03, 0.0, 0.02, 0.0, 0.06])
    return folder


def test_the_colour_range_is_the_99th_percentile_of_the_panels(picture, tmp_path):
    small = snapshots_folder(tmp_path / "a", np.linspace(0.0, 0.2, 200))   # up to 0.2 mm: far below 12 mm
    large = snapshots_folder(tmp_path / "b", np.r_[np.linspace(0.0, 3.0, 199), 40.0])  # one stray sphere
    fig, axes = plt.subplots(1, 2)
    drawn = [picture.draw_one(ax, folder) for ax, folder in zip(axes, (small, large))]
    plt.close(fig)
    assert np.allclose(drawn[0][1], np.linspace(0.0, 0.2, 200))  # [mm]
    assert picture.displacement_limits([drawn[0][1]]) == pytest.approx((0.0, np.percentile(drawn[0][1], 99)))
    low, top = picture.displacement_limits([m for _, m in drawn])
    assert low == 0.0 and 2.9 < top < 4.0  # the stray 40 mm leaves the scale alone
    assert picture.displacement_limits([np.zeros(5)]) == (0.0, 1.0)
    out = picture.draw([small, large], tmp_path / "deformed.png", titles=["a", "b"])
    assert out.stat().st_size > 10_000
