"""Multi-stage tests: each stage control holds what it must (constant volume, zero lateral strain,
constant p, a stress target, a reversal at its strain, cycles of their amplitude), a run
interrupted in its second stage and resumed ends bit for bit as an uninterrupted one, and the
single-stage spec still gives a single-stage test."""

import numpy as np
import pytest

import granulab
from granulab import api
from granulab.analysis.stages import stage_line
from granulab.errors import SpecError

STRAIN_RATE = 0.5


def run_stages(sample, tmp_path, stages, name="staged", test=None, **output):
    spec = {"sample": {"file": str(sample)}, "test": {"strain_rate": STRAIN_RATE, "stages": stages, **(test or {})},
            "record": {"every_steps": 100, "snapshots": False},
            "output": {"folder": str(tmp_path / name), "plots": False, "vtk": False, **output}}
    return granulab.run(spec, progress=False, log=lambda m: None)


def rows_of(res, number):
    return np.flatnonzero(res.history["stage"] == number)


def test_undrained_stage_keeps_the_volume_and_reports_the_pore_pressure(sample, tmp_path):
    res = run_stages(sample, tmp_path, [{"type": "drained", "until_axial_strain": 0.002},
                                        {"type": "undrained", "until_axial_strain": 0.008}])
    h, rows = res.history, rows_of(res, 2)
    assert rows.size > 5
    before = rows[0] - 1  # the last row of the drained stage: where the undrained one starts
    volume = 1 - h["volumetric_strain"]  # V/V0
    assert np.max(np.abs(volume[rows] / volume[before] - 1)) < 1e-6
    # u = σ3,0 − σ3: the lateral stress the sample lost at constant cell pressure
    assert h["pore_pressure"][rows] == pytest.approx(h["sigma3"][before] - h["sigma3"][rows], rel=1e-9, abs=1e-6)
    assert np.all(h["pore_pressure"][: before + 1] == 0)
    stage = res.summary["stages"][1]
    assert stage["type"] == "undrained" and stage["end_reason"] == "axial strain"
    # the platens land on the stage's own strain
    assert stage["end_axial_strain"] - stage["start_axial_strain"] == pytest.approx(0.008, abs=1e-9)
    assert stage["pore_pressure_ratio_end"] == pytest.approx(h["pore_pressure"][rows[-1]] / h["p"][before])


def test_oedometer_stage_has_no_lateral_strain_and_measures_k0(sample, tmp_path):
    res = run_stages(sample, tmp_path, [{"type": "oedometer", "until_stress_axial": 400e3},
                                        {"type": "oedometer", "strain_rate": -STRAIN_RATE, "until_stress_axial": 250e3}])
    h = res.history
    assert np.all(h["strain_x"] == 0) and np.all(h["strain_y"] == 0)
    loading, unloading = res.summary["stages"]
    assert loading["end_reason"] == unloading["end_reason"] == "stress_axial"
    assert h["stress_axial"][rows_of(res, 1)[-1]] >= 400e3 > h["stress_axial"][rows_of(res, 1)[-2]]
    assert h["stress_axial"][rows_of(res, 2)[-1]] <= 250e3
    assert 0 < loading["k0"] < 1.5 and loading["k0"] == pytest.approx(
        h["sigma3"][rows_of(res, 1)[-1]] / h["stress_axial"][rows_of(res, 1)[-1]])
    assert loading["constrained_modulus"] > 0 and unloading["end_axial_strain"] < loading["end_axial_strain"]


def test_isotropic_stage_reaches_its_target_and_constant_p_path_holds_p(sample, tmp_path):
    res = run_stages(sample, tmp_path, [{"type": "isotropic", "mean_stress": 300e3, "stress_rate": 3e7},
                                        {"type": "drained", "path": "constant_p", "until_axial_strain": 0.01}])
    h = res.history
    end = rows_of(res, 1)[-1]
    for column in ("stress_top", "stress_bottom", "stress_x", "stress_y"):
        assert h[column][end] == pytest.approx(300e3, rel=0.01), column
    assert h["unbalanced_force"][end] < 0.05
    rows = rows_of(res, 2)
    p0 = h["p"][end]
    assert np.max(np.abs(h["p"][rows] / p0 - 1)) < 0.01
    assert h["q"][rows[-1]] > h["q"][end] + 10e3  # it sheared
    assert res.summary["stages"][0]["bulk_modulus"] > 0 and res.summary["stages"][0]["e_log_p_slope"] > 0


def test_strain_cycles_turn_at_their_amplitude(sample, tmp_path):
    amplitude = 0.002
    res = run_stages(sample, tmp_path, [{"type": "cyclic", "drainage": "drained", "strain_amplitude": amplitude,
                                         "cycles": 2}])
    stage = res.summary["stages"][0]
    turns = np.array([t[0] for t in stage["turns"]])
    assert stage["cycles"] == 2 and stage["end_reason"] == "cycles" and turns.size == 4
    assert np.max(np.abs(turns - amplitude * np.array([1, -1, 1, -1]))) < 1e-8
    # the turning points are history rows (the loops' corners)
    assert np.min(np.abs(res.history["axial_strain"][:, None] - turns[None, :]), axis=0).max() < 1e-12


def test_stress_cycles_undrained_keep_their_amplitude(sample, tmp_path):
    amplitude = 20e3
    res = run_stages(sample, tmp_path, [{"type": "isotropic", "mean_stress": 250e3},
                                        {"type": "cyclic", "q_amplitude": amplitude, "cycles": 2, "strain_rate": 0.1}])
    stage = res.summary["stages"][1]
    q0 = res.history["q"][rows_of(res, 2)[0] - 1]
    turns = np.array([t[1] for t in stage["turns"]])
    if stage["end_reason"] == "cycles":
        assert turns.size == 4
    else:  # a loose sample may liquefy before its cycles are done: then it says so
        assert stage["end_reason"] == "liquefied" and stage["cycles_to_liquefaction"] == stage["cycles"]
    assert turns.size >= 1
    want = q0 + amplitude * np.array([1, -1, 1, -1])[: turns.size]
    assert np.max(np.abs(turns - want)) <= 0.02 * amplitude
    assert np.max(np.abs(1 - res.history["volumetric_strain"][rows_of(res, 2)]
                         - (1 - res.history["volumetric_strain"][rows_of(res, 2)[0] - 1]))) < 1e-6


def test_multi_stage_run_resumed_in_its_second_stage_is_bit_identical(sample, tmp_path):
    stages = [{"type": "isotropic", "mean_stress": 250e3},
              {"type": "drained", "until_axial_strain": 0.004},
              {"type": "undrained", "until_axial_strain": 0.006}]
    whole = run_stages(sample, tmp_path, stages, name="whole", checkpoint_every_steps=300)
    spec = {"sample": {"file": str(sample)}, "test": {"strain_rate": STRAIN_RATE, "stages": stages},
            "record": {"every_steps": 100, "snapshots": False},
            "output": {"folder": str(tmp_path / "cut"), "plots": False, "vtk": False, "checkpoint_every_steps": 300}}
    second = {"seen": False}

    def stop():  # stop in the second stage
        h = open_history(tmp_path / "cut")
        second["seen"] = second["seen"] or (h is not None and 2 in h)
        return second["seen"]

    with pytest.raises(api.RunInterrupted):
        granulab.run(spec, progress=False, log=lambda m: None, stop_when=stop)
    cut = api.Results.load(tmp_path / "cut")
    assert cut.history["stage"][-1] == 2 and cut.summary["status"].startswith("interrupted")
    resumed = granulab.resume(tmp_path / "cut", progress=False, log=lambda m: None)
    for name, values in whole.history.items():
        if name != "time":
            assert np.array_equal(values, resumed.history[name]), name
    assert np.array_equal(whole.history["time"], resumed.history["time"])
    assert [s["end_reason"] for s in resumed.summary["stages"]] == [s["end_reason"] for s in whole.summary["stages"]]


def open_history(folder):
    """The stage numbers of a running test's last checkpointed history (None before the first)."""
    path = folder / "history.csv"
    if not path.is_file():
        return None
    data = np.genfromtxt(path, delimiter=",", names=True, skip_header=1)
    return set(np.atleast_1d(data["stage"]).astype(int).tolist()) if data.size else None


def test_stress_controlled_stages_reach_their_targets(sample, tmp_path):
    res = run_stages(sample, tmp_path, [
        {"type": "anisotropic", "axial_stress": 300e3, "stress_ratio": 0.7, "stress_rate": 3e7},
        {"type": "drained", "axial_stress": 350e3, "stress_rate": 3e7}])
    h = res.history
    first, second = rows_of(res, 1)[-1], rows_of(res, 2)[-1]
    assert h["stress_axial"][first] == pytest.approx(300e3, rel=0.01)
    assert h["stress_x"][first] == pytest.approx(210e3, rel=0.01) and h["stress_y"][first] == pytest.approx(210e3, rel=0.01)
    assert h["stress_axial"][second] == pytest.approx(350e3, rel=0.01)
    assert h["sigma3"][second] == pytest.approx(h["sigma3"][first], rel=0.01)  # constant σ3 meanwhile
    assert [s["end_reason"] for s in res.summary["stages"]] == ["target stress reached"] * 2


@pytest.mark.parametrize("test_type", ["plane_strain", "true_triaxial"])
def test_plane_strain_and_true_triaxial_stages_hold_their_y_walls(sample, tmp_path, test_type):
    spec = {"sample": {"file": str(sample)},
            "test": {"type": test_type, "strain_rate": STRAIN_RATE, "stages": [
                {"type": "isotropic", "mean_stress": 200e3},
                {"type": "drained", "until_axial_strain": 0.004}] + (
                [{"type": "undrained", "until_axial_strain": 0.006}] if test_type == "plane_strain" else []),
                **({"stress_y": 250e3} if test_type == "true_triaxial" else {})},
            "record": {"every_steps": 100, "snapshots": False},
            "output": {"folder": str(tmp_path / test_type), "plots": False, "vtk": False}}
    res = granulab.run(spec, progress=False, log=lambda m: None)
    h = res.history
    shear = np.flatnonzero(h["stage"] >= 2)
    start = shear[0] - 1
    if test_type == "plane_strain":
        assert np.all(h["strain_y"][shear] == h["strain_y"][start])  # the y walls stand still
        undrained = rows_of(res, 3)
        volume = 1 - h["volumetric_strain"]
        assert np.max(np.abs(volume[undrained] / volume[undrained[0] - 1] - 1)) < 1e-6
    else:
        assert np.mean(h["stress_y"][shear[len(shear) // 2:]]) == pytest.approx(250e3, rel=0.02)
        assert np.mean(h["stress_x"][shear[len(shear) // 2:]]) == pytest.approx(h["stress_x"][start], rel=0.02)


def test_a_stage_switch_changes_wall_speeds_only(sample):
    """Starting the next stage rebuilds no neighbour list and moves nothing: it sets the walls'
    speeds and the servo's targets."""
    from granulab.config import TestSpec
    from granulab.lab.compression import setup_test
    from tests.helpers import load_sim

    sim = load_sim(sample)
    spec = TestSpec.model_validate({"stages": [{"type": "drained", "until_axial_strain": 0.001},
                                               {"type": "undrained", "until_axial_strain": 0.001}]})
    test = setup_test(sim, spec)
    while not test.control.ended:
        sim.run(100)
    builds, step, pos = sim.neighbors.builds, sim.step, sim.spheres.pos.copy()
    test.control.next_stage(sim)
    assert test.control.index == 1 and not test.control.ended
    assert sim.neighbors.builds == builds and sim.step == step and np.array_equal(sim.spheres.pos, pos)
    assert np.any(sim.walls.vel != 0)  # the undrained stage's walls move


def test_the_tests_young_scales_the_contact_forces_and_a_first_stage_restores_the_stress(sample, tmp_path):
    """test.young: under the linear law kn = E·r, so the same overlaps carry E_test/E_sample times
    the force (a sphere pair's kn; the walls' stress one step after the change, of the series
    stiffness of grain and wall), the critical step grows as √(E/E_test), and the isotropic first
    stage brings σ back to its target."""
    from granulab.config import TestSpec
    from granulab.lab.compaction import wall_stresses
    from granulab.lab.compression import setup_test
    from tests.helpers import load_sim

    stages = [{"type": "isotropic", "mean_stress": 200e3}, {"type": "drained", "until_axial_strain": 0.001}]
    sims = {}
    for factor in (1.0, 0.5):
        sim = load_sim(sample)
        young = sim.materials.materials[0].young
        spec = TestSpec.model_validate({"stages": stages, **({"young": factor * young} if factor != 1 else {})})
        setup_test(sim, spec)
        sims[factor] = sim
    # the sphere contacts keep (kn, ks) from their formation (as Yade's FrictPhys): the change gives
    # every one the new modulus's, kn = E·r for equal spheres
    pairs = [sims[f].neighbors.pairs for f in (1.0, 0.5)]
    active = pairs[0].active.astype(bool)
    assert active.sum() > 100 and np.array_equal(active, pairs[1].active.astype(bool))
    assert pairs[1].stiffness[active] == pytest.approx(0.5 * pairs[0].stiffness[active], rel=1e-12)
    for sim in sims.values():
        sim.run(1)
    # a sphere–wall contact's kn is Yade's series stiffness 2·Eg·Ew/(Eg + Ew)·r of the grain's
    # modulus Eg and the wall's Ew
    wall = sims[1.0].materials.materials[1].young
    def series(e): return e * wall / (e + wall)
    ratio = wall_stresses(sims[0.5]) / wall_stresses(sims[1.0])
    assert ratio[:4] == pytest.approx(series(0.5 * young) / series(young), rel=2e-3)  # (one step of wall motion)
    assert sims[0.5].dt_critical == pytest.approx(sims[1.0].dt_critical * 2 ** 0.5, rel=1e-12)
    res = run_stages(sample, tmp_path, stages, test={"young": 0.5 * young})
    iso = res.summary["stages"][0]
    assert iso["end_reason"] == "target stress reached" and iso["end_p"] == pytest.approx(200e3, rel=0.01)
    assert iso["end_volumetric_strain"] > iso["start_volumetric_strain"]  # softer grains: the sample compresses


def test_the_tests_young_needs_a_consolidation_stage():
    from granulab.config import TestSpec

    with pytest.raises(Exception, match="test.young changes the grains' stiffness"):
        TestSpec.model_validate({"young": 1e8})
    with pytest.raises(SpecError) as err:  # from a spec: one line naming the key and its value
        granulab.config.run_spec({"sample": {"file": "x.h5"}, "test": {"young": 1e8}})
    assert err.value.key == "test.young" and err.value.value == 1e8
    with pytest.raises(Exception, match="test.poisson"):
        TestSpec.model_validate({"poisson": 0.2, "stages": [{"type": "drained", "until_axial_strain": 0.01}]})


def test_a_stage_cut_short_by_the_tests_guard_is_in_the_results(sample, tmp_path):
    res = run_stages(sample, tmp_path, [{"type": "drained", "until_axial_strain": 0.001},
                                        {"type": "drained", "until_axial_strain": 0.01}],
                     test={"max_axial_strain": 0.002})
    first, second = res.summary["stages"]
    assert first["end_reason"] == "axial strain"
    assert second["end_reason"] == "test stopped: axial strain" and second["rows"] > 1
    assert 0.002 <= second["end_axial_strain"] < 0.003
    assert "stopped before its end, by the guard test.max_axial_strain" in stage_line(second)


def test_single_stage_spec_is_one_stage(sample, tmp_path):
    spec = {"sample": {"file": str(sample)}, "test": {"max_axial_strain": 0.002},
            "record": {"every_steps": 100, "snapshots": False},
            "output": {"folder": str(tmp_path / "one"), "plots": False, "vtk": False}}
    res = granulab.run(spec, progress=False, log=lambda m: None)
    assert np.all(res.history["stage"] == 1) and np.all(res.history["pore_pressure"] == 0)
    assert "stages" not in res.summary


@pytest.mark.parametrize("stages, key, words", [
    ([{"type": "anisotropic", "axial_stress": 1e5}], "test.stages[1]", "needs axial_stress and stress_ratio"),
    ([{"type": "drained", "until_q": 1e5}, {"type": "undrained"}], "test.stages[2]", "needs an end"),
    ([{"type": "isotropic", "mean_stress": 1e5, "until_q": 1}], "test.stages[1]", "not a key of a stage of type"),
    ([{"type": "drained", "until_q": 1e5, "strain_rat": 1}], "test.stages[1].strain_rat", "did you mean strain_rate"),
    ([{"type": "cyclic", "q_amplitude": 1e4, "strain_amplitude": 0.01, "cycles": 2}], "test.stages[1]",
     "one of q_amplitude and strain_amplitude"),
    ([{"type": "drained", "path": "slope", "until_q": 1e5}], "test.stages[1]", "dq_dp"),
    ([{"type": "drained", "strain_rate": -0.5, "until_axial_strain": 0.01}], "test.stages[1]", "point different ways"),
])
def test_bad_stage_names_its_key(stages, key, words):
    with pytest.raises(SpecError) as err:
        granulab.config.run_spec({"sample": {"file": "x.h5"}, "test": {"stages": stages}})
    assert err.value.key == key and words in str(err.value)


def test_stages_need_rigid_walls():
    with pytest.raises(SpecError, match="rigid") as err:
        granulab.config.run_spec({"sample": {"file": "x.h5"}, "test": {
            "boundary": "membrane", "stages": [{"type": "isotropic", "mean_stress": 1e5}]}})
    assert err.value.key == "test.boundary" and err.value.value == "membrane"  # one line: the key, not the table


@pytest.fixture(scope="module")
def dense_sample(tmp_path_factory):
    """The small sample compacted without friction: its densest state."""
    import json

    from tests.helpers import SMALL_SAMPLE, prepared_sample_file

    spec = json.loads(json.dumps(SMALL_SAMPLE))
    spec["compaction"]["friction_deg"] = 0.0
    return prepared_sample_file(spec, tmp_path_factory.mktemp("dense"), "dense.h5")


@pytest.mark.slow
def test_undrained_dense_sample_dilates_and_loose_one_contracts(sample, dense_sample, tmp_path):
    """The effective stress path of undrained compression climbs for a dense sample (it would
    dilate: the pore pressure falls) and falls for a loose one (it would contract)."""
    stages = [{"type": "isotropic", "mean_stress": 200e3}, {"type": "undrained", "until_axial_strain": 0.03}]
    ends = {}
    for name, path in (("loose", sample), ("dense", dense_sample)):
        res = run_stages(path, tmp_path, stages, name=name)
        undrained = res.summary["stages"][1]
        ends[name] = undrained
        assert undrained["behaviour"] == ("dilative" if name == "dense" else "contractive"), name
    assert ends["dense"]["end_p"] > 1.5 * ends["dense"]["start_p"] and ends["dense"]["pore_pressure_end"] < 0
    assert ends["loose"]["end_p"] < 0.7 * ends["loose"]["start_p"] and ends["loose"]["pore_pressure_end"] > 0
