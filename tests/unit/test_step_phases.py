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
                     "membrane_contact.sphere_membrane", "membrane_nodes._move_node"}


def test_the_step_and_its_phases_take_bundles():
    arity = _kernel_arity()
    assert arity["step.advance"] <= 11
    for name in step.PHASES:
        found = [k for k in arity if k.endswith("." + name)]
        assert found and all(arity[k] <= 11 for k in found), name
    wide = {k: v for k, v in arity.items() if v > 15 and k not in IN_PARALLEL_LOOPS}
    assert not wide, f"kernels with more than 15 arguments: {wide}"
