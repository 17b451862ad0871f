"""The field pictures: every colour bar names its quantity and unit, the contact-number change
has whole-number ticks and one colour per value, force chains and pathlines have labelled axes."""

from types import SimpleNamespace

import numpy as np
import pytest

from granulab.analysis.snapshot import Snapshot
from granulab.io import field_plots


def tiny_test(n=3, spheres=60):
    """``n`` snapshots of ``spheres`` spheres in a 5 cm box, with contacts between neighbours in
    id order and made-up fields (the contact-number change from −3 to 3)."""
    rng = np.random.default_rng(1)
    pos = rng.uniform(0.005, 0.045, (spheres, 3))
    pairs = np.stack([np.arange(spheres - 1), np.arange(1, spheres)], axis=1)
    snaps = [Snapshot(sphere_pos=pos + 1e-4 * k, sphere_radius=np.full(spheres, 0.003), axial_strain=0.0025 * k,
                      wall_pos=np.array([0, 0.05, 0, 0.05, 0, 0.05]), contact_pair=pairs,
                      contact_normal_force=rng.uniform(1, 10, spheres - 1)) for k in range(n)]
    frames = [{"rotation_increment": rng.uniform(0, 0.01, spheres),
               "rotation_accumulated": rng.uniform(0, 0.02, spheres),
               "contacts_change_last": rng.integers(-3, 4, spheres).astype(np.float64),
               "shear_strain_increment": rng.uniform(0, 0.05, spheres)} for _ in range(n)]
    return snaps, SimpleNamespace(frames=frames), SimpleNamespace(found=[[] for _ in range(n)])


@pytest.fixture(scope="module")
def pictures(tmp_path_factory):
    """What each picture of plot_fields shows, by file name: its axes' labels, its colour bar's
    label, ticks and number of colours (None without a bar)."""
    shown = {}
    save = field_plots._save

    def keep(fig, path):
        save(fig, path)  # drawn: the ticks are placed
        ax = fig.axes[0]
        bar = fig.axes[1] if len(fig.axes) > 1 else None
        colours = ax.collections[0].get_cmap().N if bar is not None and ax.collections else None
        shown[path.name] = dict(x=ax.get_xlabel(), z=ax.get_ylabel(), title=ax.get_title(),
                                bar=bar.get_ylabel() if bar else None,
                                ticks=[t for t in bar.get_yticks() if bar.get_ylim()[0] <= t <= bar.get_ylim()[1]]
                                if bar else None, colours=colours)
        return path

    patch = pytest.MonkeyPatch()
    patch.setattr(field_plots, "_save", keep)
    snaps, fields, bands = tiny_test()
    written = field_plots.plot_fields(snaps, fields, bands, tmp_path_factory.mktemp("fields"), 0.1, animation="none")
    patch.undo()
    assert all(p.is_file() for p in written)
    return shown


def test_every_colour_bar_names_its_quantity_and_unit(pictures):
    bars = {name: p["bar"] for name, p in pictures.items() if p["bar"] is not None}
    assert len(bars) == 3 * 2 + 3  # three increments at snapshots 1 and 2, the accumulated rotation at 0, 1, 2
    for name, label in bars.items():
        assert label.endswith(("[rad]", "[-]")) and label[0].isalpha(), name
    assert bars["rotation_increment_00001.png"] == "incremental rotation [rad]"
    assert bars["contacts_change_last_00002.png"] == "contact-number change since the last snapshot [-]"
    assert bars["shear_strain_increment_00001.png"] == "incremental shear strain ε_q [-]"


def test_the_contact_number_change_has_whole_number_ticks_and_colours(pictures):
    p = pictures["contacts_change_last_00001.png"]
    assert len(p["ticks"]) >= 3 and all(float(t).is_integer() for t in p["ticks"])
    assert p["colours"] == 7  # −3 … 3: one colour per value
    assert not all(float(t).is_integer() for t in pictures["shear_strain_increment_00001.png"]["ticks"])


def test_force_chains_and_pathlines_have_axes_in_metres(pictures):
    for name in ("force_chains_00000.png", "force_chains_00002.png", "pathlines.png"):
        assert (pictures[name]["x"], pictures[name]["z"]) == ("x [m]", "z [m]")
    assert " N (99th percentile)" in pictures["force_chains_00002.png"]["title"]
    assert "0.00 to 0.50 %" in pictures["pathlines.png"]["title"]


def test_field_labels_come_with_units():
    assert field_plots.field_label("shear_strain") == "shear strain [-]"
    assert field_plots.field_label("displacement_magnitude") == "displacement magnitude [m]"
    assert field_plots.field_label("rotation_increment") == "incremental rotation [rad]"
