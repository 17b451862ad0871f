"""The building blocks of the spec models: strict numbers with ranges (Range, Num, Int), the
frozen base model, the limits that stop a spec before a run wastes time, and reading and
validating TOML into a model with a one-line SpecError."""

from __future__ import annotations

import math
import numbers
import re
import tomllib
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError

from ..errors import SpecError

# A stress above young/STRESS_PER_YOUNG overlaps the particles by several per cent of their radius
# (the overlap of a contact is about 3·σ/E of the radius): the linear contact law stops meaning much.
STRESS_PER_YOUNG = 100
MIN_BODIES = 10            # fewer bodies are not a granular sample
MAX_BODIES = 100_000_000   # hard cap of a cloud, whatever the machine
BYTES_PER_SPHERE = 1600    # memory of a sphere with its contacts and neighbour lists (about 1.1 kB measured)
CLOUD_FIXED_BYTES = 16e6   # the cloud's random-number pool, whatever the count
# random placement jams near a solid fraction of 0.4 (random sequential addition): a denser cloud
# cannot be placed, and a cloud porosity below this is refused before the placement is tried
MIN_CLOUD_POROSITY = 0.5
MAX_TEST_STEPS = 1e9       # a test that needs more steps would run for days


def _fmt(x: float) -> str:
    """A bound as it is written in a spec: 1e11, 0.5, 90."""
    return format(x, ".4g").replace("e+", "e").replace("e0", "e").replace("e-0", "e-")


class Range:
    """What a number may be: a finite int or float (never a bool or a string) in [lo, hi] (each
    bound open or closed, or absent); called by pydantic before it converts the value."""

    def __init__(self, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                 hi_open: bool = False, unit: str = "", integer: bool = False):
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open
        self.unit, self.integer = unit, integer

    def text(self) -> str:
        """The allowed range in words, e.g. 'in [0, 1)', 'greater than 0', 'at least 1'."""
        unit = f" {self.unit}" if self.unit else ""
        if self.lo is not None and self.hi is not None:
            return (f"in {'(' if self.lo_open else '['}{_fmt(self.lo)}, {_fmt(self.hi)}"
                    f"{')' if self.hi_open else ']'}{unit}")
        if self.lo is not None:
            return f"{'greater than' if self.lo_open else 'at least'} {_fmt(self.lo)}{unit}"
        if self.hi is not None:
            return f"{'less than' if self.hi_open else 'at most'} {_fmt(self.hi)}{unit}"
        return ""

    def allowed(self) -> str:
        kind = "a whole number" if self.integer else "a finite number"
        return f"{kind} {self.text()}".strip()

    def __call__(self, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            what = "a boolean" if isinstance(value, bool) else f"a {type(value).__name__}"
            raise ValueError(f"{what}, not a number: must be {self.allowed()}")
        if self.integer and not isinstance(value, numbers.Integral):
            raise ValueError(f"must be {self.allowed()}")
        value = int(value) if self.integer else float(value)
        if not math.isfinite(value):
            raise ValueError(f"must be {self.allowed()}")
        below = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        above = self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi)
        if below or above:
            raise ValueError(f"must be {self.allowed()}")
        return value


def Num(lo=None, hi=None, *, lo_open=False, hi_open=False, unit=""):
    """A float field type checked by Range (see there)."""
    return Annotated[float, BeforeValidator(Range(lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit))]


def Int(lo=None, hi=None):
    """An int field type checked by Range (see there)."""
    return Annotated[int, BeforeValidator(Range(lo, hi, integer=True))]


Positive = Num(0, None, lo_open=True)
Stress = Num(1, 1e11, unit="Pa")
Fraction = Num(0, 1, lo_open=True, hi_open=True)
Damping = Num(0, 1, hi_open=True)
DtFactor = Num(0, 1, lo_open=True)
# the time step as a fraction of the critical step, when none is given: the P-wave step of the
# linear law is a bound for one contact, the Rayleigh step of Hertz–Mindlin a wave's crossing time
DEFAULT_DT_FACTOR = {"linear": 0.5, "hertz_mindlin": 0.3}
DT_FACTOR_HELP = ("time step / critical step [-] (default 0.5 of the P-wave step r·√(ρ/E) under the linear law, "
                  "0.3 of the Rayleigh step under hertz_mindlin)")


def dt_factor_for(dt_factor: float | None, contact: str) -> float:
    """The time step's fraction of the critical step: the spec's, or the law's default."""
    return DEFAULT_DT_FACTOR[contact] if dt_factor is None else dt_factor
Angle = Num(0, 90, hi_open=True, unit="degrees")
Steps = Int(1, 1_000_000_000)


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def sub_table(annotation) -> type[_Spec] | None:
    """The spec table a field holds (its annotation's _Spec class, also inside an Optional or a
    Union), or None for a plain value."""
    return next((a for a in getattr(annotation, "__args__", (annotation,)) if isinstance(a, type)
                 and issubclass(a, _Spec)), None)


def _stress_below_young(key: str, stress: float, young: float, young_key: str) -> None:
    """A SpecError unless ``stress`` is at most young/STRESS_PER_YOUNG [Pa]."""
    if stress > young / STRESS_PER_YOUNG:
        raise SpecError(key, stress, f"at most {young_key}/{STRESS_PER_YOUNG} = {_fmt(young / STRESS_PER_YOUNG)} Pa "
                                     f"(E = {_fmt(young)} Pa): above it the particles overlap by several per cent of "
                                     f"their radius")


def check_test_steps(max_axial_strain: float, strain_rate: float, dt: float, at: str, hint: str = "") -> None:
    """A SpecError on test.strain_rate unless the test reaches ``max_axial_strain`` in at most
    MAX_TEST_STEPS steps of ``dt`` [s]: steps = ε_max / (ε̇·dt). ``at`` says which time step it is,
    ``hint`` what else would help."""
    steps = max_axial_strain / (strain_rate * dt)
    if steps > MAX_TEST_STEPS:
        raise SpecError("test.strain_rate", strain_rate,
                        f"a rate that reaches test.max_axial_strain = {max_axial_strain:g} in at most "
                        f"{MAX_TEST_STEPS:,.0f} steps: {at} it takes {steps:.3g} steps; at least "
                        f"{max_axial_strain / (MAX_TEST_STEPS * dt):.3g} 1/s{hint}")


# the message of a union field, which pydantic reports member by member
UNION_MESSAGES = {
    "test.platen_friction": "'rough' (the particle friction), 'frictionless', or an angle in [0, 90) degrees",
    "test.membrane.node_mass": "'auto' or a finite number greater than 0 kg",
}


def _validate(model, data: dict, where: str | None):
    """model.model_validate(data), its first error a SpecError with the dotted key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = _dotted(err["loc"])
        cause = (err.get("ctx") or {}).get("error")
        if isinstance(cause, SpecError):  # a check across keys: its key is relative to the table it ran on
            key = ".".join(loc + [cause.key])
            raise SpecError(key, cause.value, cause.allowed, where) from None
        msg = err["msg"].replace("Value error, ", "")
        # a union field reports the member it tried: keep the field's own key and say all it takes
        while loc and (("[" in loc[-1] and not _ITEM.fullmatch(loc[-1])) or loc[-1] in ("float", "int", "str")):
            loc.pop()
        key = ".".join(loc) or "spec"
        msg = UNION_MESSAGES.get(key.removeprefix("sample.prepare."), msg)
        value = err.get("input")
        if err["type"] == "missing" and key == "sample":
            value, msg = None, "a [sample] table: one of sample.file, sample.packing or sample.prepare is needed"
        if err["type"] == "extra_forbidden":
            msg = _unknown_key_message(model, loc)
        raise SpecError(key, value, msg, where) from None


_ITEM = re.compile(r"\w+\[\d+\]")  # an item of an array of tables ("stages[2]"), not a union member's label


def _dotted(loc) -> list[str]:
    """An error's location as key parts, an item of an array of tables counted from 1 and joined
    to its array's key: ("test", "stages", 1, "until_q") → ["test", "stages[2]", "until_q"]."""
    parts = []
    for p in loc:
        if isinstance(p, int) and parts:
            parts[-1] += f"[{p + 1}]"
        else:
            parts.append(str(p))
    return parts


def _unknown_key_message(model, loc: list[str]) -> str:
    """What a key that the table ``loc[:-1]`` does not have should be: the closest of its keys."""
    import difflib

    table = model
    for name in loc[:-1]:
        field = table.model_fields.get(name.split("[")[0])
        table = sub_table(field.annotation) if field is not None else None
        if table is None:
            return "not a key of this table (granulab keys lists them)"
    keys = list(table.model_fields)
    close = difflib.get_close_matches(loc[-1], keys, n=1)
    where = f"[{'.'.join(loc[:-1])}]" if len(loc) > 1 else "the spec's top level"
    hint = f"did you mean {close[0]}? " if close else ""
    return f"not a key of {where} ({hint}its keys: {', '.join(keys)})"


def read_text(path: str | Path, key: str, what: str) -> str:
    """The text of a UTF-8 file; an unreadable or undecodable file is a SpecError naming ``key``
    and the file, and saying what the file should be (``what``)."""
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise SpecError(key, str(path), f"a readable {what} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        line = exc.object[:exc.start].count(b"\n") + 1
        raise SpecError(key, str(path), f"a {what} in UTF-8 text (byte 0x{exc.object[exc.start]:02x} on line {line} "
                                        f"is not UTF-8: save the file as UTF-8)") from None


def load_toml(path: str | Path) -> dict:
    """Parse a TOML file; an unreadable or invalid file is a SpecError."""
    path = Path(path)
    try:
        return tomllib.loads(read_text(path, "spec", "TOML file"))
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", str(path), f"valid TOML ({exc})") from None


def spec_as_toml_dict(spec: _Spec) -> dict:
    """The resolved spec (defaults filled in) as plain data, without unset optional keys."""
    return spec.model_dump(exclude_none=True)
