"""The reference of a spec's keys (granulab keys, the generated spec reference page)."""

from __future__ import annotations

import typing
from typing import Annotated

from pydantic import BeforeValidator

from .base import Range, _Spec
from .run import RunSpec


def spec_reference(model=None, prefix: str = "") -> list[tuple[str, str, str]]:
    """(dotted key, default, description) of every key of a spec model (default: a run spec)."""
    model = RunSpec if model is None else model
    rows = []
    for name, field in model.model_fields.items():
        key = f"{prefix}{name}"
        annotation = field.annotation
        sub = next((a for a in getattr(annotation, "__args__", (annotation,)) if isinstance(a, type)
                    and issubclass(a, _Spec)), None)
        if sub is not None:
            rows.append((key, "(table)", _first_paragraph(field.description or sub.__doc__ or "")))
            rows.extend(spec_reference(sub, key + "."))
            continue
        default = "required" if field.is_required() else repr(field.get_default(call_default_factory=True))
        ranges = _ranges(field.annotation, field.metadata)
        text = field.description or ""
        rows.append((key, default, f"{text}; allowed: {', '.join(ranges)}" if ranges and text else text))
    return rows


def _first_paragraph(text: str) -> str:
    """The first paragraph of a docstring as one line (a table's description is its docstring's)."""
    return " ".join(text.strip().split("\n\n")[0].split())


def _ranges(annotation, metadata=()) -> list[str]:
    """The Range texts of a field's type (its own, or its members' for an optional, a tuple, a union)."""
    found = [m.func.text() for m in metadata if isinstance(m, BeforeValidator) and isinstance(m.func, Range)
             and m.func.text()]
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is Annotated:
        return found + _ranges(args[0], args[1:])
    for arg in args:
        found += [r for r in _ranges(arg) if r not in found]
    return found
