"""The step loop's structure: its phases run in the order the module states, and no kernel takes
more arguments than its bundles make necessary."""

import ast
import inspect
from pathlib import Path

from granulab.engine.kernels import step

KERNELS = Path(step.__file__).parent


def _calls_in_step_loop() -> list[str]:
    tree = ast.parse(inspect.getsource(step))
    advance = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "advance")
    loop = next(n for n in ast.walk(advance) if isinstance(n, ast.For))
    calls = [n for n in ast.walk(loop) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)]
    calls.sort(key=lambda n: (n.lineno, n.col_offset))
    return [n.func.id for n in calls if n.func.id in step.PHASES]


def test_the_step_runs_its_phases_in_the_stated_order():
    assert _calls_in_step_loop() == list(step.PHASES)
    doc = step.__doc__
    places = [doc.index(f"``{name}``") for name in step.PHASES]
    assert places == sorted(places), "the module docstring lists the phases in another order"


def _kernel_arity() -> dict[str, int]:
    out = {}
    for path in KERNELS.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and any("njit" in ast.unparse(d) for d in node.decorator_list):
                out[f"{path.stem}.{node.name}"] = len(node.args.args)
    return out


# per-element functions called inside prange loops take arrays, not bundles (kernels.bundles says why)
IN_PARALLEL_LOOPS = {"contacts.wall_contact", "integrate.leapfrog_sphere", "integrate.leapfrog_clump",
                     "membrane_contact.sphere_membrane", "membrane_nodes._move_node", "membrane_nodes._free_node"}


def test_the_step_and_its_phases_take_bundles():
    arity = _kernel_arity()
    assert arity["step.advance"] <= 11
    for name in step.PHASES:
        found = [k for k in arity if k.endswith("." + name)]
        assert found and all(arity[k] <= 11 for k in found), name
    wide = {k: v for k, v in arity.items() if v > 15 and k not in IN_PARALLEL_LOOPS}
    assert not wide, f"kernels with more than 15 arguments: {wide}"


def test_the_phase_profile_steps_as_the_loop_does(tmp_path):
    """benchmarks/step_phases.py times the phases one call at a time: the same steps, to the bit,
    as the compiled loop (so what it times is what a run does)."""
    import importlib.util

    import numpy as np

    from granulab.bench import protocol_simulation
    from tests.helpers import lattice_packing

    spec = importlib.util.spec_from_file_location("step_phases", KERNELS.parents[3] / "benchmarks" / "step_phases.py")
    profile = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(profile)
    pos, radii, lo, hi = lattice_packing(5, 5, 8, radius=0.005, overlap=0.004, seed=3)
    packing = tmp_path / "packing.txt"
    packing.write_text(f"# box {' '.join(map(str, lo))} {' '.join(map(str, hi))}\n" +
                       "".join(f"{x} {y} {z} {r}\n" for (x, y, z), r in zip(pos, radii)))
    loop, phases = protocol_simulation(packing), protocol_simulation(packing)
    loop.run(400)
    out = profile.profile_phases(phases, 400)
    assert out["builds"] >= 1 and set(out["seconds"]) >= set(step.PHASES) - {"membrane_loads", "membrane_contacts", "node_motion"}
    for name in ("pos", "vel", "angvel", "ori"):
        assert np.array_equal(getattr(loop.spheres, name), getattr(phases.spheres, name)), name
    assert np.array_equal(loop.walls.force, phases.walls.force)
