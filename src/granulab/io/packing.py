"""Plain-text sphere packings, the format Yade's reference script writes and reads.

    # box xmin ymin zmin xmax ymax zmax
    x y z r
    ...

Lengths in metres. Blank lines and further lines starting with '#' are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import read_text
from ..errors import SpecError


@dataclass
class Packing:
    """Sphere centres (N, 3) [m], radii (N,) [m] and the box corners lo, hi (3,) [m]."""

    positions: np.ndarray
    radii: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @property
    def count(self) -> int:
        return self.radii.shape[0]

    def porosity(self) -> float:
        """1 − Σ(4/3·π·r³)/box volume (overlaps ignored) [-]."""
        solid = float(np.sum(4.0 / 3.0 * math.pi * self.radii ** 3))
        return 1.0 - solid / float(np.prod(self.hi - self.lo))


def read_packing(path: str | Path) -> Packing:
    """Read a packing file; a malformed line is a SpecError naming the file and line number."""
    path = Path(path)
    text = read_text(path, "packing", "packing file")
    box = None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            words = stripped[1:].split()
            if words and words[0] == "box":
                if box is not None:
                    raise SpecError(f"{path}:{lineno}", stripped, "a single '# box' line")
                box = _numbers(words[1:], 6, path, lineno, "'# box xmin ymin zmin xmax ymax zmax'")
            continue
        x, y, z, r = _numbers(stripped.split(), 4, path, lineno, "four numbers 'x y z r'")
        if not r > 0:
            raise SpecError(f"{path}:{lineno}", stripped, "a radius r > 0")
        rows.append((x, y, z, r))
    if box is None:
        raise SpecError(str(path), "no '# box' line", "a first line '# box xmin ymin zmin xmax ymax zmax'")
    if not rows:
        raise SpecError(str(path), "no spheres", "at least one 'x y z r' line")
    lo, hi = np.array(box[:3]), np.array(box[3:])
    if np.any(hi <= lo):
        raise SpecError(f"{path}: box", box, "max corner greater than min corner on every axis")
    data = np.array(rows, dtype=np.float64)
    return Packing(np.ascontiguousarray(data[:, :3]), np.ascontiguousarray(data[:, 3]), lo, hi)


def _numbers(words, count, path, lineno, expected):
    if len(words) != count:
        raise SpecError(f"{path}:{lineno}", " ".join(words), f"{expected} ({count} numbers, got {len(words)})")
    try:
        values = [float(w) for w in words]
    except ValueError:
        raise SpecError(f"{path}:{lineno}", " ".join(words), f"{expected} as decimal numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise SpecError(f"{path}:{lineno}", " ".join(words), f"{expected} with finite values")
    return values


def write_packing(path: str | Path, positions, radii, lo, hi) -> None:
    """Write a packing file that Yade's reference script (and read_packing) can load, exactly."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    with open(path, "w") as f:
        f.write("# box " + " ".join(repr(float(v)) for v in (*lo, *hi)) + "\n")
        for (x, y, z), r in zip(positions.tolist(), radii.tolist()):
            f.write(f"{x!r} {y!r} {z!r} {r!r}\n")
