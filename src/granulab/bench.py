"""The engine benchmark protocol (the same one Yade's and LAMMPS's reference inputs run).

A packing file is loaded between six frictionless walls at its box; spheres get Young 200 MPa,
poisson 0.3, friction 30°, density 2800 kg/m³; damping 0.03; dt = 0.5 × the P-wave step. The two
z walls move towards each other at 0.05 m/s each (50 %/s axial strain on a 0.2 m sample) and the
lateral walls stay fixed.
"""

from __future__ import annotations

import resource
import time
from pathlib import Path

from .engine.model import (GRAIN_MATERIAL, WALL_MATERIAL, Material, MaterialTable, RollingResistance,
                           critical_step, density_of)
from .engine.simulation import Simulation
from .engine.state import SphereState, WallState
from .engine.threads import POLICY, thread_report, use_threads
from .errors import SpecError
from .io.packing import read_packing

PLATEN_SPEED = 0.05  # m/s, each z wall
BENCH_GRAINS = Material(young=2e8, poisson=0.3, friction_deg=30.0, density=2800.0, name="grains")
BENCH_WALLS = Material(young=2e8, poisson=0.3, friction_deg=0.0, density=0.0, name="walls")


def protocol_simulation(packing_path: str | Path, dt: float | None = None, time_step_factor: float = 0.5,
                        damping: float = 0.03, skin: float | None = None, reorder: bool = True,
                        contact: str = "linear", rolling: RollingResistance | None = None) -> Simulation:
    """The benchmark set-up on a packing file, ready to run (dt defaults to 0.5 × the P-wave step,
    whatever the law, as Yade's reference scripts have it); ``contact``: "linear" or "hertz_mindlin"
    (E = 200 MPa and ν = 0.3 are then Young's modulus and Poisson's ratio); ``rolling``: the
    sphere pairs' rolling resistance (none by default)."""
    packing = read_packing(packing_path)
    materials = MaterialTable([BENCH_GRAINS, BENCH_WALLS], contact, rolling)
    spheres = SphereState.create(packing.positions, packing.radii, materials, material_index=GRAIN_MATERIAL)
    walls = WallState.box(packing.lo, packing.hi, material_index=WALL_MATERIAL)
    if dt is None:
        dt = time_step_factor * critical_step("linear", spheres.radius, density_of(spheres.radius, spheres.mass),
                                              BENCH_GRAINS.young, BENCH_GRAINS.poisson)
    sim = Simulation(spheres, walls, materials, dt=dt, damping=damping, skin=skin, reorder=reorder)
    sim.walls.vel[sim.walls.index("z-")] = PLATEN_SPEED
    sim.walls.vel[sim.walls.index("z+")] = -PLATEN_SPEED
    return sim


def run_benchmark(packing_path: str | Path, steps: int, threads: int | str | None = None,
                  skin: float | None = None) -> dict:
    """Time ``steps`` steps of the protocol (compilation excluded) and return the figures."""
    if not (isinstance(steps, int) and steps >= 1):
        raise SpecError("steps", steps, "a whole number of steps >= 1")
    use_threads(threads)
    sim = protocol_simulation(packing_path, skin=skin)
    sim._advance(0)  # compile (or load from cache) before timing
    POLICY.tuner_for_run().reset_counts()
    t0 = time.perf_counter()
    sim.run(steps)
    seconds = time.perf_counter() - t0
    pairs, wall_contacts = sim.contact_count()
    n = sim.spheres.count
    return {
        "engine": "granulab",
        "protocol": "bench",
        "packing": str(packing_path),
        "spheres": n,
        "steps": steps,
        **thread_report(),
        "dt": sim.dt,
        "seconds": round(seconds, 4),
        "steps_per_s": round(steps / seconds, 2),
        "particle_steps_per_s": round(n * steps / seconds, 0),
        "contacts": pairs + wall_contacts,
        "sphere_contacts": pairs,
        "wall_contacts": wall_contacts,
        "candidate_pairs": sim.neighbors.pairs.size,
        "rebuilds": sim.neighbors.builds - 1,
        "skin": sim.neighbors.skin,
        "engine_bytes_per_sphere": round(sim.state_nbytes() / n, 1),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
    }
