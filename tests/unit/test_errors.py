"""Bad input is a SpecError whose message names the key and the value."""

import math

import pytest

from tests.helpers import make_sim
from granulab.engine.model import Material, MaterialTable
from granulab.engine.simulation import Simulation, critical_time_step
from granulab.engine.state import SphereState, WallState
from granulab.errors import SpecError

GOOD = dict(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0)


@pytest.mark.parametrize("key, value", [
    ("young", 0.0), ("young", -1e8), ("young", math.nan), ("poisson", -0.1), ("friction_deg", -1.0),
    ("friction_deg", 90.0), ("friction_deg", 120.0), ("density", -5.0), ("density", math.inf),
])
def test_bad_material(key, value):
    with pytest.raises(SpecError) as info:
        Material(**{**GOOD, key: value})
    assert info.value.key == key
    assert f"{key} = {value!r}" in str(info.value)


def test_zero_density_is_for_walls_only():
    mats = MaterialTable([Material(**{**GOOD, "density": 0.0}, name="wallmat")])
    with pytest.raises(SpecError, match=r"density = 0\.0.*wallmat|wallmat.*density = 0\.0"):
        SphereState.create([(0, 0, 0)], [0.01], mats)


@pytest.mark.parametrize("radius", [0.0, -0.01, math.nan, math.inf])
def test_bad_radius(radius):
    mats = MaterialTable([Material(**GOOD)])
    with pytest.raises(SpecError) as info:
        SphereState.create([(0, 0, 0), (1, 0, 0)], [0.01, radius], mats)
    assert "radius of sphere 1" in str(info.value) and repr(float(radius)) in str(info.value)


def test_sphere_outside_walls():
    with pytest.raises(SpecError) as info:
        make_sim([(0.0, 0.0, 0.0), (0.0, 0.0, 1.5)], [0.01, 0.01], box=((-1, -1, -1), (1, 1, 1)))
    msg = str(info.value)
    assert "position of sphere 1" in msg and "1.5" in msg and "z+" in msg


def test_time_step_above_critical():
    mats = MaterialTable([Material(**GOOD)])
    spheres = SphereState.create([(0.0, 0.0, 0.0)], [0.01], mats)
    dt_cr = critical_time_step(spheres, mats)
    assert dt_cr == pytest.approx(0.01 * math.sqrt(2600.0 / 1e8), rel=1e-14)
    walls = WallState.box((-1, -1, -1), (1, 1, 1))
    with pytest.raises(SpecError) as info:
        Simulation(spheres, walls, mats, dt=1.01 * dt_cr)
    assert info.value.key == "dt" and repr(1.01 * dt_cr) in str(info.value)
    Simulation(spheres, walls, mats, dt=dt_cr)  # the limit itself is allowed


@pytest.mark.parametrize("damping", [1.0, -0.1, 1.5, math.nan])
def test_damping_outside_range(damping):
    with pytest.raises(SpecError) as info:
        make_sim([(0.0, 0.0, 0.0)], [0.01], damping=damping)
    assert info.value.key == "damping" and f"damping = {damping!r}" in str(info.value)


def test_bad_box_and_wall_name():
    with pytest.raises(SpecError, match="box"):
        WallState.box((0, 0, 0), (1, 0, 1))
    with pytest.raises(SpecError, match="'w-'"):
        WallState.box((0, 0, 0), (1, 1, 1)).index("w-")


@pytest.mark.parametrize("name, value", [("mass", 0.0), ("mass", -1.0), ("inertia", math.nan), ("radius", -0.01)])
def test_bad_mass_inertia_radius_given_directly(name, value):
    """Arrays set by hand after SphereState.create are checked by the Simulation too."""
    mats = MaterialTable([Material(**GOOD)])
    spheres = SphereState.create([(0.0, 0.0, 0.0), (0.1, 0.0, 0.0)], [0.01, 0.01], mats)
    getattr(spheres, name)[1] = value
    with pytest.raises(SpecError) as info:
        Simulation(spheres, WallState.box((-1, -1, -1), (1, 1, 1)), mats, dt=1e-6)
    assert f"{name} of sphere 1" in str(info.value) and repr(float(value)) in str(info.value)


def test_non_finite_velocity_given_directly():
    mats = MaterialTable([Material(**GOOD)])
    spheres = SphereState.create([(0.0, 0.0, 0.0)], [0.01], mats)
    spheres.vel[0, 2] = math.inf
    with pytest.raises(SpecError, match="vel of sphere 0"):
        Simulation(spheres, WallState.box((-1, -1, -1), (1, 1, 1)), mats, dt=1e-6)


def test_spec_error_survives_pickling():
    # campaign workers send their errors back to the main process
    import pickle

    from granulab.errors import SpecError

    err = pickle.loads(pickle.dumps(SpecError("cloud.count", 10, "at least 20", where="spec.toml")))
    assert (err.key, err.value, err.allowed, err.where) == ("cloud.count", 10, "at least 20", "spec.toml")
    assert str(err) == "spec.toml: cloud.count = 10 is invalid: at least 20"


def test_an_engine_error_reports_the_tests_step_once():
    """An error raised inside the steps carries the simulation's step; the test reports it as its
    own step (the preparation's steps taken off) exactly once, and a message without a step is
    left as it is."""
    import math
    import pickle
    from types import SimpleNamespace

    from granulab.errors import SimulationError
    from granulab.lab.compression import engine_error

    test = SimpleNamespace(step0=1000, start_stress=math.nan,
                           spec=SimpleNamespace(confining_stress=200e3, servo="stiffness"))
    assert str(engine_error(test, SimulationError("a rebuild failed", step=1500))) == "step 500: a rebuild failed"
    assert str(engine_error(test, SimulationError("no step here"))) == "no step here"
    again = pickle.loads(pickle.dumps(SimulationError("x", step=7)))
    assert (str(again), again.step) == ("step 7: x", 7)
