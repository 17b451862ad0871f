"""Lateral boundaries of a compression test, each behind the one protocol ``Boundary``:

* ``rigid``: the four lateral walls (or a cylindrical sample's cylinder), servo-controlled
  (lab.servo) — rigid.RigidBoundary;
* ``membrane``: membrane sheets on the two x faces, rigid frictionless y walls (the design of
  docs/reference_study.md) — membrane.MembraneBoundary(closed=False);
* ``sleeve``: one closed membrane around the four lateral faces — membrane.MembraneBoundary(closed=True);
* ``equivalent_force``: no boundary bodies; σ3 on the outermost particles of the free lateral
  faces — equivalent_force.EquivalentForceBoundary (its grid kernels in face_grid); on a
  cylindrical sample, of the cells of a grid round its surface —
  equivalent_force_cylinder.CylinderEquivalentForceBoundary.

A boundary installs itself on the prepared sample (the walls it replaces are parked out of reach,
common.park_walls), says which walls the servo drives, and measures the sample's lateral state
for the history (common.Lateral):

    V (enclosed volume: walls' box, membrane's enclosed volume, or the equivalent-force boundary's
    column estimate), the sizes (w, d, h) with w·d·h = V, and the lateral stresses (walls: force /
    area; membrane: the applied pressure's resultant per unit projected area; equivalent force: σ3).

The platens' stress uses the current mean cross-section V/h (for rigid walls w·d; for a flexible
boundary the usual triaxial area correction A = A0·(1 − εv)/(1 − ε1)).

A new boundary implements ``Boundary`` in a module of its own and is named in ``make_boundary``
(and in the spec's allowed values of test.boundary).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ...config import TestSpec
from ...engine.simulation import Simulation
from .common import Lateral, lateral_walls, mean_diameter, park_walls
from .equivalent_force import EquivalentForceBoundary
from .equivalent_force_cylinder import CylinderEquivalentForceBoundary
from .membrane import MembraneBoundary, outside_membrane
from .rigid import RigidBoundary

__all__ = ["Boundary", "Lateral", "lateral_walls", "RigidBoundary", "MembraneBoundary", "EquivalentForceBoundary",
           "CylinderEquivalentForceBoundary", "make_boundary",
           "mean_diameter", "park_walls", "outside_membrane"]


@runtime_checkable
class Boundary(Protocol):
    """What a compression test asks of its lateral boundary."""

    name: str        # the spec's test.boundary
    volume0: float   # V at the start of the test [m³], set by install and restore

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        """Put the boundary on the prepared sample (and seat it); sets volume0."""

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        """Take up a checkpoint's ``state()`` on a simulation restored with the membrane and
        walls the boundary had installed."""

    def state(self) -> dict:
        """What restore needs, JSON-serialisable (for the checkpoint)."""

    def servo_targets(self, sim: Simulation, spec: TestSpec) -> dict[int, float]:
        """{wall index: target stress [Pa]} of the walls the servo drives (empty: none)."""

    def extent(self, sim: Simulation) -> np.ndarray:
        """The sample's sizes (w, d, h) [m] with w·d·h = V."""

    def start_size(self, sim: Simulation, box: np.ndarray) -> np.ndarray:
        """The sizes (w, d, h) [m] the test's strains are measured from, once installed: the walls'
        ``box`` where the boundary starts there, the seated sizes where seating changed them."""

    def lateral(self, sim: Simulation) -> Lateral:
        """The sample's lateral state for one history row."""

    def escaped(self, sim: Simulation) -> int:
        """How many particles have left the boundary (0 where the stability check covers it)."""


def make_boundary(spec: TestSpec, cylinder: bool = False) -> Boundary:
    """The boundary object of ``spec.boundary`` (not installed yet) for a box or, with
    ``cylinder``, a cylindrical sample."""
    if spec.boundary == "rigid":
        return RigidBoundary()
    if spec.boundary in ("membrane", "sleeve"):
        return MembraneBoundary(closed=spec.boundary == "sleeve" or cylinder)  # a cylinder's: the closed tube
    return CylinderEquivalentForceBoundary() if cylinder else EquivalentForceBoundary()
