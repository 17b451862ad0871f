"""Every tutorial and how-to page (and the README's example) runs as written, at a tiny size
(tests/docs/runner.py), and leaves what the page says it leaves."""

import csv
import json
from pathlib import Path

import pytest

from tests.docs.runner import REPO, TINY_BODIES, run_page

pytestmark = pytest.mark.slow


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def test_first_triaxial(tmp_path):
    done = run_page("tutorial_first_triaxial.md", tmp_path)
    assert "results in results/demo" in done["granulab run"].stdout
    first = tmp_path / "results" / "first_test"
    s = summary(first)
    assert s["status"] == "finished" and s["units"].startswith("SI units")
    assert s["particles"] <= TINY_BODIES and "peak_friction_deg" in s and "mohr_coulomb_deg" in s
    for plot in ("q_friction_vs_axial_strain", "volumetric_vs_axial_strain", "stress_path_s_t", "void_ratio_vs_log_p"):
        assert (first / "plots" / f"{plot}.png").is_file(), plot
    assert "did you mean confining_stress" in done["granulab run typo.toml"].stderr
    assert "q at the end" in done["python block 0"].stdout


def test_membrane_and_sleeve(tmp_path):
    (tmp_path / "validation").mkdir()
    (tmp_path / "validation" / "deformed_sample_picture.py").write_text(
        (REPO / "validation" / "deformed_sample_picture.py").read_text())
    done = run_page("tutorial_membrane.md", tmp_path)
    for name, boundary in (("loose_b_membrane", "membrane"), ("loose_b_sleeve", "sleeve")):
        folder = tmp_path / "results" / name
        assert summary(folder)["status"] == "finished"
        assert (folder / "vtk" / "membrane.pvd").is_file(), boundary
    assert (tmp_path / "loose_b_boundaries.png").is_file()
    assert "φp" in done["python block 0"].stdout


def test_calibration_sweep(tmp_path):
    done = run_page("tutorial_sweep.md", tmp_path)
    with open(tmp_path / "results" / "friction_sweep" / "table.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and all(r["status"] == "finished" for r in rows)
    phi = {float(r["test.particle_friction_deg"]): float(r["peak friction angle [°]"].lstrip("≥ ")) for r in rows}
    assert phi[10.0] < phi[40.0]  # friction raises the peak even at the tiny size
    assert "particle friction [°]" in done["python block 0"].stdout


def test_yade_packing(tmp_path):
    run_page("howto_yade_packing.md", tmp_path)
    s = summary(tmp_path / "results" / "from_packing")
    assert s["status"] == "finished" and s["clumps"] == 0


def test_dask_campaign(tmp_path):
    done = run_page("howto_dask.md", tmp_path)
    assert "finished" in done["python block 0"].stdout
    with open(tmp_path / "results" / "dask_sweep" / "table.csv") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["finished", "finished"]


def test_readme_example(tmp_path):
    page = tmp_path / "README.md"
    page.write_text((REPO / "README.md").read_text())
    done = run_page(page, tmp_path)
    s = summary(tmp_path / "results" / "loose_b_dr02")
    assert s["status"] == "finished" and s["clumps"] > 0
    assert "results/loose_b_dr02" in done["python block 0"].stdout


def test_density(tmp_path):
    done = run_page("tutorial_density.md", tmp_path)
    assert "relative density Dr" in done["granulab prepare examples/prepare_loose_b.toml -o loose_b.h5"].stdout
    with open(tmp_path / "results" / "density_sweep" / "table.csv") as f:
        rows = {float(r["sample.prepare.compaction.target_relative_density"]): r for r in csv.DictReader(f)}
    assert sorted(rows) == [0.1, 0.5, 0.9] and all(r["status"] == "finished" for r in rows.values())
    porosity = [float(rows[dr]["sample porosity [-]"]) for dr in (0.1, 0.5, 0.9)]
    assert porosity[0] > porosity[1] > porosity[2]  # denser with Dr, whatever the size
    error = done["granulab prepare too_loose.toml -o too_loose.h5"].stderr
    assert "compaction.target_void_ratio = 0.95" in error and "e between" in error
    assert not (tmp_path / "too_loose.h5").exists()


def test_plane_strain(tmp_path):
    run_page("tutorial_plane_strain.md", tmp_path)
    folder = tmp_path / "results" / "plane_strain"
    s = summary(folder)
    assert s["test_type"] == "plane_strain" and s["status"] == "finished"
    assert "shear_bands" in s and "band_onset_strain" in s  # measured (a band or none, at this size)
    assert any((folder / "plots" / "fields").glob("*.png"))


def test_paraview(tmp_path):
    done = run_page("tutorial_paraview.md", tmp_path)
    out = done["python block 0"].stdout
    assert "spheres with" in out and "clump_id" in out and "displacement_magnitude" in out


def test_stages_tutorial(tmp_path):
    done = run_page("tutorial_stages.md", tmp_path)
    results = tmp_path / "results"
    iso = summary(results / "isotropic")
    assert [s["end_reason"] for s in iso["stages"]] == ["target stress reached"] * 4
    assert "K = " in done["granulab run examples/stages_isotropic.toml"].stdout
    oed = summary(results / "oedometer")
    assert [s["end_reason"] for s in oed["stages"]] == ["stress_axial"] * 2 and 0 < oed["stages"][0]["k0"] < 1.5
    for name in ("undrained_loose", "undrained_dense", "cyclic_undrained"):
        s = summary(results / name)
        assert s["status"] == "finished" and s["stages"][1]["type"] in ("undrained", "cyclic"), name
        assert (results / name / "plots" / "stages_pore_pressure.png").is_file(), name
    assert "undrained_loose" in done["python block 0"].stdout and (tmp_path / "undrained_paths.png").is_file()
    campaign = results / "critical_state_campaign"
    assert (campaign / "critical_states.md").is_file() and (campaign / "plots" / "critical_state_line.png").is_file()
    assert "φcs = " in done["python block 1"].stdout


def test_cylinder(tmp_path):
    done = run_page("tutorial_cylinder.md", tmp_path)
    for name in ("cylinder_rigid", "cylinder_membrane", "cylinder_rough"):
        s = summary(tmp_path / "results" / name)
        assert s["status"] == "finished" and s["specimen"]["shape"] == "cylinder", name
    for name in ("cylinder_membrane", "cylinder_rough"):
        folder = tmp_path / "results" / name
        assert (folder / "plots" / "fields" / "deformed_specimen.png").is_file()
        assert (folder / "vtk" / "membrane.pvd").is_file()
        assert summary(folder)["localisation"] in ("band", "bulging", "diffuse")
    assert "localisation" in done["python block 0"].stdout
    ciu = summary(tmp_path / "results" / "cylinder_ciu")
    assert ciu["status"] == "finished" and [st["type"] for st in ciu["stages"]] == ["isotropic", "undrained"]
