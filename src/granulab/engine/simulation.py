"""Simulation: owns the state, the neighbour list, the updaters and the writers, and runs the step loop.

Each call to :meth:`Simulation.run` advances the compiled loop by as many steps as it can (until
an updater or a writer is due, a neighbour-list rebuild is needed, or the run ends). Updaters and
writers are Python callables ``fn(sim)`` with a trigger (engine.operations): at a step where
they are due, the updaters run first (wall servos set ``sim.walls.vel`` or ``sim.walls.pos``),
then the writers, which only read (``sim.walls.force``, ``sim.unbalanced_force()`` and so on).
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Callable

import numpy as np

from ..errors import SimulationError, SpecError
from .kernels.bundles import Scratch, StepControl
from .kernels.laws import refresh_contact_constants
from .kernels.measure import kinetic_energy, pair_elastic_energy, unbalanced_force, wall_contact_stiffness
from .kernels.membrane_geometry import region_bounds
from .kernels import step as step_kernel
from .kernels.step import advance
from .membrane import MembraneContacts, MembraneState
from .model import MaterialTable, hertz_constants, pair_stiffness
from .neighbors import NeighborList
from .operations import Operation, Periodic
from .threads import POLICY as THREADS
from .state import ClumpState, SphereState, WallState, check_inside_walls, first_non_finite


class Rebuild(IntEnum):
    """What the compiled loop leaves to rebuild when it returns early."""

    NOTHING = step_kernel.REBUILD_NOTHING
    LISTS = step_kernel.REBUILD_LISTS  # a sphere or a wall moved beyond its travel allowance
    MEMBRANE_CANDIDATES = step_kernel.REBUILD_MEMBRANE_CANDIDATES  # only membrane nodes did


def critical_time_step(spheres: SphereState, materials: MaterialTable) -> float:
    """The critical step of the spheres under the table's law [s] (MaterialTable.critical_time_step:
    P-wave r·√(ρ/E) for the linear law, Rayleigh for Hertz–Mindlin), ρ from the actual mass."""
    return materials.critical_time_step(spheres.radius, spheres.mass, spheres.material)


class Simulation:
    """A DEM simulation of spheres and rigid clumps of spheres between walls (planes, or a cylinder and planes).

    dt: time step [s] (must not exceed the P-wave critical step); damping: Cundall ratio λ [-] in
    [0, 1); gravity: acceleration vector [m/s²]; skin: Verlet skin [m] (default 0.1 × mean radius);
    clumps: the rigid clumps whose members are spheres with ``spheres.clump >= 0`` (none: every
    sphere is a body of its own). membrane: the membrane sheets (none: rigid walls only).
    neighbors: a NeighborList already built for exactly this state
    (a restored checkpoint), used as it is instead of a fresh build.
    """

    def __init__(self, spheres: SphereState, walls: WallState, materials: MaterialTable, dt: float,
                 damping: float = 0.0, gravity=(0.0, 0.0, 0.0), skin: float | None = None,
                 reorder: bool = True, clumps: ClumpState | None = None, neighbors: NeighborList | None = None,
                 membrane: MembraneState | None = None):
        self.spheres = spheres
        self.walls = walls
        self.materials = materials
        self.clumps = clumps if clumps is not None else ClumpState.empty()
        self.membrane = membrane if membrane is not None else MembraneState.empty()
        self.membrane_contacts = MembraneContacts()
        self._check_clumps()
        for name in ("mass", "inertia", "radius"):
            values = getattr(spheres, name)
            bad = np.flatnonzero(~(np.isfinite(values) & (values > 0)))
            if bad.size:
                raise SpecError(f"{name} of sphere {spheres.ids[bad[0]]}", float(values[bad[0]]),
                                "a finite value > 0 (mass in kg, inertia in kg·m², radius in m)")
        bad = first_non_finite(spheres)
        if bad is not None:
            name, i = bad
            raise SpecError(f"{name} of sphere {spheres.ids[i]}", getattr(spheres, name)[i].tolist(), "finite values")
        for name, idx in (("sphere material", spheres.material), ("wall material", walls.material)):
            if idx.size and (idx.min() < 0 or idx.max() >= len(materials)):
                raise SpecError(name, int(idx.max()), f"an index in 0 .. {len(materials) - 1}")
        self.dt_critical = critical_time_step(spheres, materials)
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise SpecError("dt", dt, "a finite time step > 0 s")
        if dt > self.dt_critical:
            raise SpecError("dt", dt, f"at most the critical time step {self.dt_critical:.6g} s "
                                      f"(P-wave estimate min r·sqrt(ρ/E)); use a safety factor such as 0.5")
        if not (math.isfinite(damping) and 0 <= damping < 1):
            raise SpecError("damping", damping, "a Cundall damping ratio in [0, 1)")
        self.gravity = np.asarray(gravity, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(self.gravity)):
            raise SpecError("gravity", gravity, "three finite components in m/s²")
        check_inside_walls(spheres, walls)
        self.step = 0
        self.clock = (0.0, 0)
        self._dt = float(dt)
        self.damping = float(damping)
        if skin is None:
            skin = 0.1 * float(spheres.radius.mean())
        if not (math.isfinite(skin) and skin > 0):
            raise SpecError("skin", skin, "a finite Verlet skin > 0 m")
        if neighbors is None:
            self.neighbors = NeighborList(skin, reorder=reorder)
            self.rebuild()
        else:
            self.neighbors = neighbors
            self.clumps.refresh_members(spheres)
            self._build_membrane_candidates()
        self.updaters: list[Operation] = []  # change the state, run first
        self.halt_requested = False  # set by an updater (halt()) to end run() after the current step
        self.writers: list[Operation] = []   # only read it, run after the updaters

    # --- the clock: time = t0 + (step − s0)·dt with clock = (t0, s0) set where dt or time is set, so
    # that the time of a step does not depend on how the run was cut into calls of the loop
    @property
    def dt(self) -> float:
        """Time step [s]."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        self.clock = (self.time, self.step)
        self._dt = float(value)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        t0, s0 = self.clock
        return t0 + (self.step - s0) * self._dt

    @time.setter
    def time(self, value: float) -> None:
        self.clock = (float(value), self.step)

    # --- the wall contacts' history, per (sphere slot, wall): copies of what the neighbour list
    # keeps per (sphere, wall) candidate (NeighborList.wall_shear, wall_active, wall_force)
    @property
    def wall_shear(self) -> np.ndarray:
        """Shear force of each sphere's contact with each wall [N] (n, w, 3); a copy."""
        return self.neighbors.per_sphere_and_wall(self.neighbors.wall_shear, self.spheres.count, self.walls.count)

    @property
    def wall_active(self) -> np.ndarray:
        """1 where a sphere touches a wall (n, w); a copy."""
        return self.neighbors.per_sphere_and_wall(self.neighbors.wall_active, self.spheres.count, self.walls.count)

    @property
    def wall_contact_force(self) -> np.ndarray:
        """Force of each sphere on each wall in the last step [N] (n, w, 3; 0 where not in contact); a copy."""
        return self.neighbors.per_sphere_and_wall(self.neighbors.wall_force, self.spheres.count, self.walls.count)

    def add_updater(self, fn: Callable[["Simulation"], None], every: int = 1, name: str = "") -> Operation:
        """Run ``fn(sim)``, which may change the state, after every ``every``-th step from now on."""
        op = Operation(fn, Periodic(every, start=self.step), name or getattr(fn, "__name__", "updater"))
        self.updaters.append(op)
        return op

    def add_writer(self, fn: Callable[["Simulation"], None], *every: int, name: str = "") -> Operation:
        """Run ``fn(sim)``, which only reads, after every ``every[k]``-th step from now on (for each
        k; once at a step where two fall), after the updaters."""
        op = Operation(fn, Periodic(*every, start=self.step), name or getattr(fn, "__name__", "writer"))
        self.writers.append(op)
        return op

    def operations(self) -> list[Operation]:
        """The updaters, then the writers, in the order they run."""
        return self.updaters + self.writers

    def _check_clumps(self) -> None:
        c, s = self.clumps, self.spheres
        owner = s.clump[s.clump >= 0]
        if owner.size and owner.max() >= c.count:
            raise SpecError("clump index of a sphere", int(owner.max()), f"an index in 0 .. {c.count - 1}")
        if c.count and np.bincount(owner, minlength=c.count).min() == 0:
            raise SpecError("clumps", c.count, "clumps that each have at least one member sphere")
        for name, values in (("clump mass", c.mass), ("clump inertia", c.inertia)):
            ok = np.isfinite(values) & (values > 0)
            bad = np.flatnonzero(~(ok if ok.ndim == 1 else ok.all(axis=1)))
            if bad.size:
                raise SpecError(f"{name} of clump {bad[0]}", values[bad[0]].tolist(), "finite values > 0")

    def rebuild(self) -> None:
        """Rebuild the neighbour lists now (run() does it whenever the skin is used up)."""
        self.neighbors.build(self.spheres, self.walls)
        self.clumps.refresh_members(self.spheres)
        self._build_membrane_candidates()

    def _build_membrane_candidates(self) -> None:
        nb = self.neighbors
        self.membrane_contacts.build(self.spheres, self.membrane, nb.skin, nb.pos_at_build, nb.reach)

    def attach_membrane(self, membrane: MembraneState) -> None:
        """Put ``membrane`` into the simulation (replacing any other) and rebuild the lists."""
        self.membrane = membrane
        self.membrane_contacts = MembraneContacts()
        self.rebuild()

    def membrane_volume(self) -> float:
        """Volume enclosed by the membrane and the walls bounding its region [m³] at the current
        positions (MembraneState.enclosed_volume)."""
        m = self.membrane
        return m.enclosed_volume(*region_bounds(self.walls.pos, m.region))

    def _membrane_moved_beyond(self) -> bool:
        m = self.membrane
        if m.node_count == 0:
            return False
        k = self.membrane_contacts
        return bool(np.any(np.sum((m.node_pos - k.node_pos_at_build) ** 2, axis=1) > k.node_reach ** 2))

    def scale_radii(self, factor: float) -> None:
        """Grow (factor m > 1) or shrink every sphere about its centre, as internal compaction does:
        radius ×m, mass ×m³, inertia ×m⁵, and the constants of existing contacts ×m (linear kn, ks)
        or ×√m (Hertz–Mindlin kno, kso ∝ √R*).
        New contacts take their stiffness from the new radii. The lists are rebuilt only once the
        growth since the last build, with the displacements, has used up half the skin."""
        if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor > 0):
            raise SpecError("factor", factor, "a finite radius scale factor > 0")
        s = self.spheres
        if self.dt > self.dt_critical * factor:  # dt_cr = r·sqrt(ρ/E) scales with r
            raise SpecError("factor", factor, f"a factor that keeps dt = {self.dt:.6g} s below the critical "
                                              f"step {self.dt_critical * factor:.6g} s of the scaled spheres")
        s.radius *= factor
        s.mass *= factor ** 3
        s.inertia *= factor ** 5
        c = self.clumps
        if c.count:
            s.offset *= factor
            c.mass *= factor ** 3
            c.volume *= factor ** 3
            c.inertia *= factor ** 5
            c.angmom *= factor ** 5  # ω stays as it was
            c.place_members(s)
        pairs = self.neighbors.pairs
        law_factor = factor if self.materials.contact == "linear" else math.sqrt(factor)
        pairs.stiffness[pairs.active.astype(bool)] *= law_factor  # the others are set when they touch
        self.dt_critical = critical_time_step(s, self.materials)

    def set_elastic_materials(self, table: MaterialTable) -> None:
        """Replace the material table by one that differs in its elastic constants (young,
        poisson), and give every existing sphere contact the constants of the new table (kn, ks of
        the linear law, kno, kso of Hertz–Mindlin are kept from a contact's formation, as in Yade;
        the wall contacts read the table at every step). The stored shear forces are kept."""
        if table.contact != self.materials.contact:
            raise SpecError("contact", table.contact, f"the simulation's contact law {self.materials.contact!r}")
        self.materials = table
        pairs, s = self.neighbors.pairs, self.spheres
        m = table.kernel_arrays()
        refresh_contact_constants(m.law, m.young, m.poisson, s.radius, s.material, pairs.first, pairs.neighbor,
                                  pairs.active, pairs.stiffness)
        self.dt_critical = critical_time_step(s, table)

    def halt(self) -> None:
        """End the current run() after this step's updaters and writers (an updater calls it when
        what it controls has reached its end, e.g. a test stage)."""
        self.halt_requested = True

    def run(self, nsteps: int) -> None:
        """Advance up to ``nsteps`` steps, calling the updaters and then the writers when they are
        due; fewer when an updater calls halt()."""
        if not (isinstance(nsteps, (int, np.integer)) and nsteps >= 0):
            raise SpecError("nsteps", nsteps, "a whole number of steps >= 0")
        target = self.step + int(nsteps)
        tuner = THREADS.tuner_for_run()
        while self.step < target:
            chunk = min(target - self.step, tuner.piece_steps())
            tuner.start()
            for op in self.operations():
                chunk = min(chunk, op.next_due - self.step)
            # an updater may have moved a wall by position, or grown the spheres
            limits = self.neighbors.travel_limits(self.spheres)
            if self.neighbors.moved_beyond(self.spheres, self.walls, limits):
                self.rebuild()
                limits = self.neighbors.travel_limits(self.spheres)
            elif self._membrane_moved_beyond():
                self._build_membrane_candidates()
            done, what = self._advance(chunk, limits)
            self.step += done
            if what == Rebuild.MEMBRANE_CANDIDATES:
                self._build_membrane_candidates()
            elif what == Rebuild.LISTS:
                try:
                    self.rebuild()
                except SimulationError as exc:
                    raise SimulationError(str(exc), step=self.step) from None
            tuner.stop(done)  # (the list builds count: they run on the same threads)
            for op in self.operations():
                if op.trigger.fire(self.step):
                    op.fn(self)
            if self.halt_requested:  # an updater ended the run here (after this step's operations)
                self.halt_requested = False
                return

    def _advance(self, nsteps: int, limits: tuple[np.ndarray, float] | None = None) -> tuple[int, int]:
        """Run the compiled loop; it stops early when a sphere or wall travelled beyond its limit
        (by default NeighborList.travel_limits). Returns (steps done, what to rebuild: a Rebuild)."""
        return advance(*self.kernel_arrays(nsteps, limits))

    def kernel_arrays(self, nsteps: int, limits: tuple[np.ndarray, float] | None = None) -> tuple:
        """The arguments of kernels.step.advance for ``nsteps`` steps: the bundles of kernels.bundles,
        each made by the object that owns its arrays."""
        nb, m, k = self.neighbors, self.membrane, self.membrane_contacts
        if limits is None:
            limits = nb.travel_limits(self.spheres)
        g = self.gravity
        control = StepControl(int(nsteps), int(self.step), self.dt, self.damping, float(g[0]), float(g[1]),
                              float(g[2]), int(m.update_every))
        law, sheet = m.kernel_arrays()
        return (control, self.materials.kernel_arrays(), self.spheres.kernel_arrays(), self.clumps.kernel_arrays(),
                nb.wall_arrays(self.walls), nb.pairs.kernel_arrays(), nb.travel(limits, k.node_reach),
                law, sheet, k.kernel_arrays(), Scratch(nb.pairs.touching, m.clip_scratch, k.node_moved))

    # --- measures
    def unbalanced_force(self) -> float:
        """Mean ‖resultant force‖ of free bodies (spheres and clumps) / mean ‖contact force‖ [-]:
        how far the sample is from static equilibrium (0: every body's forces balance)."""
        p, s, c = self.neighbors.pairs, self.spheres, self.clumps
        return float(unbalanced_force(s.force, s.mass, s.fixed, s.clump, c.force, c.mass, c.fixed, self.gravity,
                                      p.force, p.active, self.neighbors.wall_force, self.neighbors.wall_active))

    def wall_stiffness(self) -> np.ndarray:
        """Each wall's contact stiffness [N/m]: the sum of dFn/dun over its sphere contacts
        (kernels.measure.wall_contact_stiffness), what a stress servo sizes its wall's move by."""
        nb, s, w, m = self.neighbors, self.spheres, self.walls, self.materials
        out = np.zeros(w.count)
        wall_contact_stiffness(m.kernel_arrays(), s.radius, s.material, s.pos, nb.wall_arrays(w), out)
        return out

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the free bodies [J]
        (½·m·‖v‖² + ½·I·‖ω‖² for a sphere, ½·M·‖V‖² + ½·L·ω for a clump)."""
        s, c = self.spheres, self.clumps
        return float(kinetic_energy(s.vel, s.angvel, s.mass, s.inertia, s.fixed, s.clump,
                                    c.vel, c.angvel, c.angmom, c.mass, c.fixed))

    def body_count(self) -> int:
        """Free-standing spheres plus clumps."""
        return int(np.count_nonzero(self.spheres.clump < 0)) + self.clumps.count

    def elastic_energy(self) -> float:
        """Energy stored in the contact springs of the last step, walls included [J]: Σ ½·kn·un² +
        ½·‖Fs‖²/ks under the linear law, Σ 2/5·kno·un^(5/2) + ½·‖Fs‖²/(kso·√un) under Hertz–Mindlin
        (the shear spring's energy at its current tangent stiffness, as Yade's normElastEnergy and
        shear energy count it)."""
        p, s, w, m, nb = self.neighbors.pairs, self.spheres, self.walls, self.materials, self.neighbors
        hertz = m.contact == "hertz_mindlin"
        wall_part = 0.0
        for wi in range(w.count):
            on = nb.wall_active.astype(bool) & (nb.wall_list == wi)  # the wall's candidates in contact
            if not on.any():
                continue
            owner = nb.wall_owner[on]
            r, ms, mw = s.radius[owner], s.material[owner], w.material[wi]
            force = nb.wall_force[on]
            fn = np.abs(np.sum(force * nb.wall_normal[on], axis=1))
            ft2 = np.sum(force ** 2, axis=1) - fn ** 2
            if hertz:  # the overlap of the force, un = (Fn/kno)^(2/3)
                kno, kso = hertz_constants(m.young[mw], r, m.poisson[mw], m.young[ms], r, m.poisson[ms])
                un = (fn / kno) ** (2.0 / 3.0)
                normal, ks = 0.4 * fn * un, kso * np.sqrt(un)
            else:
                kn, ks = pair_stiffness(m.young[mw], r, m.poisson[mw], m.young[ms], r, m.poisson[ms])
                normal = 0.5 * fn ** 2 / kn
            wall_part += float(np.sum(normal) + np.sum(np.where(ks > 0, 0.5 * ft2 / np.where(ks > 0, ks, 1), 0)))
        return float(pair_elastic_energy(p.force, p.overlap, p.normal, p.stiffness, p.active, m.law)) + wall_part

    def contact_count(self) -> tuple[int, int]:
        """(sphere–sphere contacts, sphere–wall and sphere–membrane contacts) of the last step."""
        walls = int(np.count_nonzero(self.neighbors.wall_active)) + self.membrane_contacts.contact_count()
        return int(np.count_nonzero(self.neighbors.pairs.active)), walls

    def coordination_number(self) -> float:
        """Mean number of contacts per free body (sphere or clump), walls included [-]."""
        pairs, walls = self.contact_count()
        s, c = self.spheres, self.clumps
        free = int(np.count_nonzero(~s.fixed & (s.clump < 0))) + int(np.count_nonzero(~c.fixed))
        return (2 * pairs + walls) / free if free else math.nan

    def state_nbytes(self) -> int:
        """Bytes held by the engine's arrays (state, pair list, history, buffers)."""
        s = sum(getattr(self.spheres, n).nbytes for n in SphereState.PER_SPHERE)
        s += sum(getattr(self.clumps, n).nbytes for n in ClumpState.PER_CLUMP)
        nb = self.neighbors
        return s + nb.pairs.nbytes() + nb.pos_at_build.nbytes + sum(
            a.nbytes for a in (nb.wall_start, nb.wall_list, nb.wall_owner, nb.wall_shear, nb.wall_active, nb.wall_force))
