"""A sample prepared to a void ratio or a relative density (compaction.target_void_ratio,
target_relative_density): e = n/(1 − n), Dr = (e_max − e)/(e_max − e_min), with e_max and e_min
the cloud compacted at friction_deg and without friction, measured and stored with the sample."""

import copy

import pytest

from granulab.config import preparation_spec
from granulab.errors import SpecError
from granulab.io.samples import sample_digest, save_sample
from granulab.lab.compaction import REFD_TOLERANCE, compact
from granulab.lab.density import SampleDensity, porosity_of, sample_density, void_ratio, void_ratio_at
from granulab.lab.preparation import initial_simulation, prepare
from tests.helpers import SMALL_SAMPLE  # about 330 spheres, friction_deg 30°, 200 kPa


def spec(**compaction):
    data = copy.deepcopy(SMALL_SAMPLE)
    data["compaction"].update(compaction)
    return preparation_spec(data)


def compacted_at(friction_deg):
    """The cloud of SMALL_SAMPLE compacted on its own at this friction: (digest, porosity)."""
    sim = initial_simulation(spec(friction_deg=friction_deg))
    result = compact(sim, 200e3)
    return sample_digest(sim), result.porosity


@pytest.fixture(scope="module")
def ends():
    """Independent compactions of the same cloud: e_max's (friction 30°) and e_min's (friction 0)."""
    return {"max": compacted_at(30.0), "min": compacted_at(0.0)}


@pytest.fixture(scope="module")
def by_relative_density():
    return {dr: prepare(spec(target_relative_density=dr)) for dr in (0.0, 0.5, 1.0)}


def test_conversions():
    assert void_ratio(0.4) == pytest.approx(2 / 3) and porosity_of(2 / 3) == pytest.approx(0.4)
    assert void_ratio_at(0.0, 0.6, 0.8) == 0.8 and void_ratio_at(1.0, 0.6, 0.8) == 0.6
    assert void_ratio_at(0.25, 0.6, 0.8) == pytest.approx(0.75)


def test_stored_ends_are_those_of_independent_compactions(ends, by_relative_density):
    e_max, e_min = void_ratio(ends["max"][1]), void_ratio(ends["min"][1])
    assert e_max - e_min > 0.05  # the test below would not tell them apart otherwise
    for _, meta in by_relative_density.values():
        assert meta["e_max"] == e_max and meta["e_min"] == e_min and meta["e_max_friction_deg"] == 30.0
        assert meta["maximum_porosity"] == ends["max"][1] and meta["minimum_porosity"] == ends["min"][1]


def test_relative_density_0_and_1_are_the_two_ends(ends, by_relative_density):
    loose, meta0 = by_relative_density[0.0]
    dense, meta1 = by_relative_density[1.0]
    assert sample_digest(loose) == ends["max"][0] and meta0["void_ratio"] == meta0["e_max"]
    assert sample_digest(dense) == ends["min"][0] and meta1["void_ratio"] == meta1["e_min"]
    assert meta0["relative_density"] == 0.0 and meta1["relative_density"] == 1.0
    assert meta0["refd_friction_deg"] == 30.0 and meta1["refd_friction_deg"] == 0.0
    # the test friction is set on both, as on every prepared sample
    assert loose.materials.materials[0].friction_deg == dense.materials.materials[0].friction_deg == 30.0


def test_a_middle_relative_density_lies_between(by_relative_density):
    sim, meta = by_relative_density[0.5]
    e_min, e_max, e = meta["e_min"], meta["e_max"], meta["void_ratio"]
    assert e_min < e < e_max
    target = porosity_of(void_ratio_at(0.5, e_min, e_max))
    assert abs(meta["porosity"] - target) <= REFD_TOLERANCE * target
    assert meta["relative_density"] == pytest.approx((e_max - e) / (e_max - e_min))
    assert 0.0 < meta["refd_friction_deg"] < 30.0
    assert meta["stress"] == pytest.approx(200e3, rel=0.01) and meta["unbalanced_force"] < 0.03


def test_a_target_void_ratio_is_reached(ends):
    e_min, e_max = void_ratio(ends["min"][1]), void_ratio(ends["max"][1])
    target = e_min + 0.6 * (e_max - e_min)
    sim, meta = prepare(spec(target_void_ratio=target))
    n = porosity_of(target)
    assert abs(meta["porosity"] - n) <= REFD_TOLERANCE * n
    assert meta["void_ratio"] == pytest.approx(void_ratio(meta["porosity"]))
    assert meta["e_max"] == e_max and meta["e_min"] == e_min  # REFD's steps needed e_min: it is stored
    assert meta["relative_density"] == pytest.approx(0.4, abs=0.05)


@pytest.mark.parametrize("key", ["target_void_ratio", "target_porosity"])
def test_an_unreachable_target_is_one_error_line_with_the_range(ends, key):
    n_min, n_max = ends["min"][1], ends["max"][1]
    for e in (void_ratio(n_min) - 0.05, void_ratio(n_max) + 0.05):
        value = round(e if key == "target_void_ratio" else porosity_of(e), 3)
        with pytest.raises(SpecError) as info:
            prepare(spec(**{key: value}))
        text = str(info.value)
        assert info.value.key == f"compaction.{key}" and info.value.value == value and "\n" not in text
        if key == "target_void_ratio":
            assert f"e between {void_ratio(n_min):.3f} (friction 0) and {void_ratio(n_max):.3f} (friction 30°)" in text
        else:
            assert f"n between {n_min:.4f} (friction 0) and {n_max:.4f} (friction 30°)" in text
        assert "by internal compaction at 200 kPa" in text


def test_a_target_porosity_is_prepared_as_before(ends):
    # the one target key of earlier versions: the same sample as REFD down from friction_deg gives
    n = ends["min"][1] + 0.5 * (ends["max"][1] - ends["min"][1])
    from granulab.lab.compaction import compact_to_porosity

    sim = initial_simulation(spec())
    result = compact_to_porosity(sim, 200e3, n, ends["min"][1])
    prepared, meta = prepare(spec(target_porosity=n))
    assert sample_digest(prepared) == sample_digest(sim) and meta["porosity"] == result.porosity
    assert meta["minimum_porosity"] == ends["min"][1] and meta["e_max"] == void_ratio(ends["max"][1])


def test_only_one_target_key():
    for keys in ({"target_porosity": 0.4, "target_void_ratio": 0.7},
                 {"target_void_ratio": 0.7, "target_relative_density": 0.5},
                 {"target_porosity": 0.4, "target_relative_density": 0.5}):
        with pytest.raises(SpecError) as info:
            spec(**keys)
        second = list(keys)[1]
        assert info.value.key == f"compaction.{second}" and "give only one of" in str(info.value)


def test_a_relative_density_needs_a_compaction_friction():
    with pytest.raises(SpecError) as info:
        spec(target_relative_density=0.5, friction_deg=0.0)
    assert info.value.key == "compaction.target_relative_density" and "friction_deg" in str(info.value)
    with pytest.raises(SpecError) as info:
        spec(target_relative_density=1.5)
    assert info.value.key == "compaction.target_relative_density" and "[0, 1]" in str(info.value)


def test_the_ends_are_stored_in_the_sample_file(by_relative_density, tmp_path):
    sim, meta = by_relative_density[0.5]
    path = tmp_path / "medium.h5"
    save_sample(path, sim, meta)
    density = sample_density(path)
    assert density == SampleDensity.from_meta(meta)
    assert (density.e_min, density.e_max, density.void_ratio) == (meta["e_min"], meta["e_max"], meta["void_ratio"])
    assert density.relative_density == meta["relative_density"] and density.e_max_friction_deg == 30.0
    assert density.stress == 200e3
    assert density.summary() == (f"void ratio e = {meta['void_ratio']:.3f}, relative density Dr = "
                                 f"{meta['relative_density']:.2f} (e_min = {meta['e_min']:.3f} without friction, "
                                 f"e_max = {meta['e_max']:.3f} at friction 30°, at 200 kPa)")


def test_a_sample_without_the_ends_reads_as_unknown():
    # the metadata of a sample file written before void ratios were stored
    old = {"porosity": 0.4, "spec": {"compaction": {"stress": 200e3, "friction_deg": 0.0}}}
    density = SampleDensity.from_meta(old)
    assert density.void_ratio == pytest.approx(2 / 3)
    assert density.e_min is None and density.e_max is None and density.relative_density is None
    assert density.summary() == "void ratio e = 0.667"


def test_a_dense_target_below_what_refd_reaches_is_an_error_that_says_so():
    # lowering the friction to zero after the loose compaction leaves this small sample looser
    # than the frictionless compaction of its fresh cloud: Dr 0.95 is out of REFD's reach here
    try:
        sim, meta = prepare(spec(target_relative_density=0.95))
    except SpecError as exc:
        text = str(exc)
        assert exc.key == "compaction.target_relative_density" and "\n" not in text
        assert "REFD reaches from friction 30° at 200 kPa: at most " in text
        reached = float(text.split("at most ")[1].split(" ")[0])
        assert 0.5 < reached < 0.95 - 0.01 and "or 1 (the frictionless compaction itself)" in text
    else:  # where REFD does get there, it is within its band
        target = porosity_of(void_ratio_at(0.95, meta["e_min"], meta["e_max"]))
        assert abs(meta["porosity"] - target) <= REFD_TOLERANCE * target
