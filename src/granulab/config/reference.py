"""The reference of a spec's keys (granulab keys, the generated spec reference page)."""

from __future__ import annotations

import types
import typing
from typing import Annotated, Literal, NamedTuple

from pydantic import BeforeValidator

from .base import Range, sub_table
from .run import RunSpec


class KeyRow(NamedTuple):
    """One key of a spec: dotted key, default (repr, "required" or "(table)"), description with its
    unit and allowed range, and its type in words ("number", "integer", "text", "one of …", …)."""
    key: str
    default: str
    description: str
    type: str


def spec_reference(model=None, prefix: str = "") -> list[KeyRow]:
    """Every key of a spec model (default: a run spec), tables first, each followed by its keys."""
    model = RunSpec if model is None else model
    rows = []
    for name, field in model.model_fields.items():
        key = f"{prefix}{name}"
        annotation = field.annotation
        sub = sub_table(annotation)
        if sub is not None:
            many = typing.get_origin(annotation) is list  # an array of tables, [[key]] in TOML
            rows.append(KeyRow(key, "[] (tables)" if many else "(table)",
                               _first_paragraph(field.description or sub.__doc__ or ""),
                               "list of tables" if many else "table"))
            rows.extend(spec_reference(sub, key + ("[]." if many else ".")))
            continue
        default = "required" if field.is_required() else repr(field.get_default(call_default_factory=True))
        ranges = _ranges(field.annotation, field.metadata)
        text = field.description or ""
        rows.append(KeyRow(key, default, f"{text}; allowed: {', '.join(ranges)}" if ranges and text else text,
                           type_words(field.annotation)))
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


_TYPE_WORDS = {float: "number", int: "integer", str: "text", bool: "true or false", dict: "table"}


def type_words(annotation) -> str:
    """A field's type as a user reads it: "number", "integer", "text", "one of 'a', 'b'", "list of
    3 numbers", "number or text", with "or nothing" where the key may be left out (None)."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is Annotated:
        return type_words(args[0])
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        words = [type_words(a) for a in args if a is not type(None)]
        text = " or ".join(dict.fromkeys(words))
        return text + (" or nothing" if type(None) in args else "")
    if origin in (tuple, list):
        items = [a for a in args if a is not Ellipsis]
        item = type_words(items[0]) if items else "value"
        plural = ("lists" + item[4:]) if item.startswith("list of") else item if item.endswith("s") else item + "s"
        if origin is tuple and Ellipsis not in args and len(set(map(str, items))) == 1:
            return f"list of {len(items)} {plural}"
        return f"list of {plural}"
    if origin is dict:
        return "table"
    if isinstance(annotation, type) and annotation in _TYPE_WORDS:
        return _TYPE_WORDS[annotation]
    return getattr(annotation, "__name__", str(annotation))
