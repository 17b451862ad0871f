"""Every example spec runs end to end at a tiny size (fewer particles in a box or cylinder shrunk to
keep the cloud porosity, a short test), so that none of them rots."""

import copy
from pathlib import Path

import pytest

import granulab
from granulab.config import campaign_spec, load_toml, preparation_spec, run_spec
from granulab.lab.campaign import expand_runs, load_base, set_dotted
from granulab.lab.preparation import prepare

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.toml"))
TINY = 250


def shrink_preparation(prep: dict) -> dict:
    prep = copy.deepcopy(prep)
    cloud = prep.setdefault("cloud", {})
    count = cloud.get("count")
    if count is not None and count > TINY:
        factor = (TINY / count) ** (1 / 3)
        key = "cylinder" if "cylinder" in cloud else "box"  # [diameter, height] or the box's sides
        cloud[key] = [b * factor for b in cloud.get(key, [0.1, 0.1, 0.2])]
        cloud["count"] = TINY
    return prep


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs_at_a_tiny_size(path, tmp_path):
    data = load_toml(path)
    if "parameters" in data and "curves" in data:  # a calibration: its curves read, every run valid at the ranges' ends
        from granulab.config import calibration_spec
        from granulab.lab.calibration import Calibration

        from granulab.lab.calibration import calibration_base, check_parameters, curve_path

        spec = calibration_spec(dict(data, folder=str(tmp_path / "calibration")), where=str(path))
        if spec.synthetic is not None and not curve_path(spec, 0, path.parent).is_file():
            # a synthetic check, its curves made by `granulab calibrate --synthetic`: the spec alone
            check_parameters(spec, calibration_base(spec, path.parent))
            return
        assert Calibration(spec, path.parent, log=lambda m: None).measured[0]["axial_strain"].size >= 10
        return
    if "base" in data:  # a campaign: every run's spec is valid (running them is the campaign tests' job)
        spec = campaign_spec(data)
        base = load_base(spec, path.parent)
        runs = expand_runs(spec)
        assert len(runs) >= 4
        for overrides in runs:
            run = copy.deepcopy(base)
            for key, value in {**spec.set, **overrides}.items():
                set_dotted(run, key, value)
            run_spec(run)
        return
    if "sample" not in data:  # a preparation spec
        sim, meta = prepare(preparation_spec(shrink_preparation(data)))
        assert meta["unbalanced_force"] < 0.03 and 0.2 < meta["porosity"] < 0.6
        return
    run_spec(data)  # the example as written is valid
    if "file" in data["sample"]:  # a test of a sample another example prepares: its tutorial runs both
        assert (path.parent / data["sample"]["file"]).name in {p.name for p in tutorial_samples()}
        return
    data = copy.deepcopy(data)
    if "prepare" in data["sample"]:
        data["sample"]["prepare"] = shrink_preparation(data["sample"]["prepare"])
    data["test"]["max_axial_strain"] = 0.004
    data["record"] = {"every_steps": 200, "every_strain": 0.001}
    data["output"] = {"folder": str(tmp_path / "out"), "plots": True}
    res = granulab.run(data, progress=False)
    assert res.summary["status"] == "finished"
    assert res.history["axial_strain"][-1] == pytest.approx(0.004, abs=2e-4)
    assert (tmp_path / "out" / "plots" / "stress_path.png").is_file()


def tutorial_samples() -> list[Path]:
    """The sample files the docs' tutorials tell `granulab prepare` to write (its -o)."""
    import re

    docs = Path(__file__).resolve().parents[2] / "docs"
    return [Path(m) for page in docs.glob("*.md") for m in re.findall(r"granulab prepare \S+ -o (\S+)", page.read_text())]
