"""The layers of the package: the lab uses the engine's public modules, never its kernels; the
lateral boundaries all implement one protocol and import without a cycle."""

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import granulab
from granulab.lab import boundaries

SRC = Path(granulab.__file__).parent


def imported_modules(path: Path) -> set[str]:
    """The absolute names of the granulab modules a source file imports (at any depth)."""
    package = ".".join(path.relative_to(SRC.parent).with_suffix("").parts[:-1])
    if path.name == "__init__.py":
        package = ".".join(path.relative_to(SRC.parent).parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[:len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n for n in names if n.startswith("granulab")}


@pytest.mark.parametrize("layer", ["lab", "analysis", "io"])
def test_layers_above_the_engine_do_not_import_its_kernels(layer):
    for path in sorted((SRC / layer).rglob("*.py")):
        kernels = [n for n in imported_modules(path) if n.startswith("granulab.engine.kernels")]
        assert not kernels, f"{path.relative_to(SRC)} imports {kernels}"


def test_lab_does_not_import_the_front_door():
    for path in sorted((SRC / "lab").rglob("*.py")):
        assert "granulab.api" not in imported_modules(path), path


def test_every_boundary_implements_the_protocol():
    protocol = {name for name, _ in inspect.getmembers(boundaries.Boundary, inspect.isfunction) if name[0] != "_"}
    assert {"install", "restore", "state", "servo_targets", "extent", "lateral", "escaped"} <= protocol
    for boundary in (boundaries.RigidBoundary(), boundaries.MembraneBoundary(closed=False),
                     boundaries.MembraneBoundary(closed=True), boundaries.EquivalentForceBoundary()):
        assert isinstance(boundary, boundaries.Boundary), type(boundary).__name__
        for name in protocol:
            mine = inspect.signature(getattr(type(boundary), name))
            theirs = inspect.signature(getattr(boundaries.Boundary, name))
            assert list(mine.parameters) == list(theirs.parameters), (type(boundary).__name__, name)
    # no boundary is another's subclass: each is whole on its own
    classes = (boundaries.RigidBoundary, boundaries.MembraneBoundary, boundaries.EquivalentForceBoundary)
    assert all(cls.__mro__[1:] == (object,) for cls in classes)


@pytest.mark.parametrize("module", ["rigid", "membrane", "equivalent_force", "face_grid", "common"])
def test_each_boundary_module_imports_alone(module):
    """A module that needs another only through an import cycle fails when it is imported first."""
    code = f"import granulab.lab.boundaries.{module}"
    subprocess.run([sys.executable, "-c", code], check=True)
