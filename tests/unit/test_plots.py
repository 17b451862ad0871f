"""The plots of a compression test: titles in words, σ2 where the test has one, the s–t path and
e against log p."""

import numpy as np
import pytest
from PIL import Image

from granulab.io import plots
from granulab.lab.compression import HISTORY_COLUMNS

NAMES = {"triaxial": "Triaxial compression", "plane_strain": "Plane-strain compression",
         "true_triaxial": "True triaxial compression"}


def history(test_type: str) -> dict:
    """A made-up history of 30 rows: σ3 = 100 kPa, σ1 rising to 300 kPa, σ2 at 160 kPa in a
    plane-strain or true triaxial test, e falling from 0.70 to 0.66 as p rises."""
    e1 = np.linspace(0.0, 0.05, 30)
    s1 = 100e3 + 200e3 * (1 - np.exp(-e1 / 0.01))
    s3 = np.full_like(e1, 100e3)
    s2 = s3 if test_type == "triaxial" else np.full_like(e1, 160e3)
    h = {name: np.zeros_like(e1) for name, _, _ in HISTORY_COLUMNS}
    h.update(step=np.arange(30.0), axial_strain=e1, stress_top=s1, stress_bottom=s1, stress_axial=s1,
             stress_x=s3, stress_y=s2, sigma3=s3, q=s1 - s3, p=(s1 + s2 + s3) / 3,
             friction_mobilized=np.degrees(np.arcsin((s1 - s3) / (s1 + s3))), volumetric_strain=-e1 / 5,
             void_ratio=np.linspace(0.70, 0.66, 30))
    return h


@pytest.fixture
def figures(monkeypatch):
    """What each plot drew, by file name: (title, x scale, {legend label: (x, y) of its line})."""
    drawn = {}
    save = plots._save

    def keep(fig, path, title=""):
        ax = fig.axes[0]
        lines = {line.get_label(): (line.get_xdata(), line.get_ydata()) for line in ax.get_lines()}
        drawn[path.name] = (ax.get_title(), ax.get_xscale(), lines)
        return save(fig, path, title)

    monkeypatch.setattr(plots, "_save", keep)
    return drawn


@pytest.mark.parametrize("test_type", sorted(NAMES))
def test_plots_are_titled_in_words_and_the_title_is_in_the_file(test_type, tmp_path, figures):
    paths = plots.plot_history(history(test_type), {"test_type": test_type, "peak_friction_deg": 30.0},
                               tmp_path, title=test_type)
    names = {p.name for p in paths}
    assert {"q_friction_vs_axial_strain.png", "volumetric_vs_axial_strain.png", "stress_path.png",
            "platen_stresses.png", "principal_stresses_vs_axial_strain.png", "stress_path_s_t.png",
            "void_ratio_vs_log_p.png"} == names
    for p in paths:
        assert p.stat().st_size > 10_000
        title = Image.open(p).text["Title"]
        assert title == figures[p.name][0] and title.startswith(NAMES[test_type] + ": ")
        assert "_" not in title  # no identifier such as plane_strain


def test_without_a_title_the_summary_names_the_test(tmp_path, figures):
    plots.plot_history(history("plane_strain"), {"test_type": "plane_strain"}, tmp_path)
    assert figures["stress_path.png"][0] == "Plane-strain compression: stress path p–q"


@pytest.mark.parametrize("test_type, sigma2", [("triaxial", False), ("plane_strain", True), ("true_triaxial", True)])
def test_the_principal_stress_plot_has_sigma2_where_the_test_sets_it(test_type, sigma2, tmp_path, figures):
    h = history(test_type)
    plots.plot_history(h, {"test_type": test_type}, tmp_path)
    lines = figures["principal_stresses_vs_axial_strain.png"][2]
    labels = [k for k in lines if k.startswith("σ")]
    assert labels[0] == "σ1 (platens)" and labels[-1].startswith("σ3")
    assert ("σ2 (y walls)" in labels) == sigma2 and len(labels) == 2 + sigma2
    if sigma2:
        assert np.allclose(lines["σ2 (y walls)"][1], h["stress_y"] / 1e3)
    assert np.allclose(lines["σ1 (platens)"][1], h["stress_axial"] / 1e3)


def test_s_t_path_and_void_ratio_against_log_p(tmp_path, figures):
    h = history("triaxial")
    plots.plot_history(h, {"test_type": "triaxial", "peak_friction_deg": 30.0}, tmp_path)
    _, scale, lines = figures["stress_path_s_t.png"]
    s, t = lines["stress path"]
    assert np.allclose(s, (h["stress_axial"] + h["sigma3"]) / 2e3)
    assert np.allclose(t, (h["stress_axial"] - h["sigma3"]) / 2e3)
    assert s[-1] == pytest.approx(199.3, abs=0.1) and t[-1] == pytest.approx(99.3, abs=0.1)  # kPa
    line = lines["t = s·sin φp (φp = 30.0°)"]
    assert line[1][1] / line[0][1] == pytest.approx(0.5)  # sin 30°
    _, scale, lines = figures["void_ratio_vs_log_p.png"]
    assert scale == "log"
    p, e = next(iter(lines.values()))
    assert np.allclose(p, h["p"] / 1e3) and np.allclose(e, h["void_ratio"])


def test_unknown_test_types_read_as_words():
    assert plots.type_in_words("plane_strain") == "Plane-strain compression"
    assert plots.type_in_words("simple_shear") == "Simple shear"
    assert plots.type_in_words(None) == ""
