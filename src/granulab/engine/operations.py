"""What runs between calls of the step loop: updaters and writers, each with a trigger.

After the steps of a piece, :meth:`Simulation.run` runs, at a step where their trigger is due,
first the *updaters* (they change the state: a wall servo sets wall velocities, the
equivalent-force boundary sets the spheres' external forces), in the order they were added, and
then the *writers* (they only read: history rows, snapshots), in the order they were added. So a
writer always sees the state the updaters left for the next step.

A trigger is due at every multiple of each of its periods from where it started: ``Periodic(100)``
every 100 steps; ``Periodic(100, 37)`` every 100 steps and every 37 steps (either). Its state
(the step each period is next due at) goes into checkpoints under the operation's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import SpecError


class Periodic:
    """Due every ``periods[k]`` steps, for each k (a step where two fall is one call)."""

    def __init__(self, *periods: int, start: int = 0):
        if not periods:
            raise SpecError("periods", periods, "at least one period in steps")
        for p in periods:
            if not (isinstance(p, (int, np.integer)) and p >= 1):
                raise SpecError("every", p, "an interval of at least 1 step")
        self.periods = tuple(int(p) for p in periods)
        self.next_due = [start + p for p in self.periods]

    def due_at(self) -> int:
        """The next step at which the trigger is due."""
        return min(self.next_due)

    def fire(self, step: int) -> bool:
        """True if due at ``step``; then every period due there moves on to its next multiple."""
        due = False
        for k, p in enumerate(self.periods):
            if step >= self.next_due[k]:
                self.next_due[k] += p
                due = True
        return due

    def state(self) -> list[int]:
        return list(self.next_due)

    def restore(self, next_due) -> None:
        """Set the steps each period is next due at (as ``state()`` gave them; one int: all)."""
        values = [int(v) for v in (next_due if isinstance(next_due, (list, tuple)) else [next_due] * len(self.periods))]
        if len(values) != len(self.periods):
            raise SpecError("trigger state", next_due, f"{len(self.periods)} steps, one per period")
        self.next_due = values


@dataclass
class Operation:
    """A callable ``fn(sim)`` run when ``trigger`` is due; ``name`` keys its checkpoint state."""

    fn: Callable
    trigger: Periodic
    name: str = ""

    @property
    def next_due(self) -> int:
        return self.trigger.due_at()
