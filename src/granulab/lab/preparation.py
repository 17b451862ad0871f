"""Sample preparation: cloud → internal compaction (→ REFD) → a sample ready for a test.

``prepare(spec)`` follows SPEC section 2: a seeded random cloud in the box (spheres, or randomly
oriented clumps of the spec's templates with the volume of the cloud's spheres), six fixed
frictionless walls at the box, growth to the target stress with the compaction friction (or down
to a target porosity by REFD), optionally the wall servo to anisotropic stresses, then the particle
friction set to the test value.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .. import __version__
from ..config import ParticlesSpec, PreparationSpec, spec_as_toml_dict
from ..engine.bodies import build_bodies
from ..engine.model import Material, MaterialTable
from ..engine.simulation import Simulation, critical_time_step
from ..engine.state import SphereState, WallState
from ..engine.templates import ClumpTemplate, particle_a, particle_b
from .cloud import make_cloud
from .clump_cloud import make_clump_cloud
from .compaction import box_porosity, compact, compact_to_porosity, minimum_porosity
from .servo import servo_to_stresses

GRAINS, WALLS = 0, 1  # material indices


def particle_templates(spec: ParticlesSpec) -> tuple[list[ClumpTemplate], list[float]]:
    """The templates of the particles spec and their fractions."""
    def one(shape, b_distance, spheres, key):
        if shape == "A":
            return particle_a()
        if shape == "B":
            return particle_b(b_distance)
        return ClumpTemplate.from_spheres(spheres, name="user", key=key)

    if spec.shape != "mix":
        return [one(spec.shape, spec.b_distance, None, "particles")], [1.0]
    templates = [one(t.shape, t.b_distance, t.spheres, f"particles.mix.{k}.spheres") for k, t in enumerate(spec.mix)]
    return templates, [t.fraction for t in spec.mix]


def initial_simulation(spec: PreparationSpec) -> Simulation:
    """The cloud of ``spec`` between its six walls, at rest, with the compaction friction."""
    m, cloud, comp = spec.material, spec.cloud, spec.compaction
    lo, hi = np.zeros(3), np.array(cloud.box, dtype=np.float64)
    materials = MaterialTable([Material(m.young, m.poisson, comp.friction_deg, m.density, "grains"),
                               Material(m.young, m.poisson, 0.0, 0.0, "walls")])
    templates, fractions = particle_templates(spec.particles)
    clumps = None
    if all(t.count == 1 for t in templates):
        positions, radii = make_cloud(lo, hi, cloud.r_mean, cloud.r_rel_fuzz, count=cloud.count,
                                      porosity=cloud.porosity, seed=cloud.seed)
        spheres = SphereState.create(positions, radii, materials, material_index=GRAINS)
    else:
        centres, orientations, scales, kind = make_clump_cloud(lo, hi, cloud.r_mean, cloud.r_rel_fuzz, templates,
                                                               fractions, count=cloud.count, porosity=cloud.porosity,
                                                               seed=cloud.seed)
        spheres, clumps = build_bodies(centres, orientations, scales, templates, kind, materials, GRAINS)
    walls = WallState.box(lo, hi, material_index=WALLS)
    dt = comp.dt_factor * critical_time_step(spheres, materials)
    return Simulation(spheres, walls, materials, dt=dt, damping=comp.damping, clumps=clumps)


def prepare(spec: PreparationSpec, progress: Callable[[dict], None] | None = None) -> tuple[Simulation, dict]:
    """Prepare the sample of ``spec``; returns (simulation, metadata for the sample file)."""
    comp = spec.compaction
    options = dict(unbalanced_max=comp.unbalanced_max, max_steps=comp.max_steps, progress=progress)
    sim = initial_simulation(spec)
    meta = {}
    if comp.target_porosity is None:
        result = compact(sim, comp.stress, **options)
    else:
        densest = minimum_porosity(lambda: initial_simulation(spec), comp.stress, material=GRAINS, **options)
        result = compact_to_porosity(sim, comp.stress, comp.target_porosity, densest, material=GRAINS, **options)
        meta["minimum_porosity"] = densest
        meta["refd_friction_deg"] = sim.materials.materials[GRAINS].friction_deg
    if comp.anisotropic_stress is not None:
        servo = servo_to_stresses(sim, comp.anisotropic_stress, reference_speed=comp.servo_speed,
                                  unbalanced_max=comp.unbalanced_max, max_steps=comp.max_steps)
        meta["wall_stresses"] = servo["wall_stresses"]
        result.steps += servo["steps"]
        result.seconds += servo["seconds"]
        result.mean_stress = float(np.mean(servo["wall_stresses"]))
        result.unbalanced_force = servo["unbalanced_force"]
        result.porosity = box_porosity(sim)
    sim.materials.set_friction(GRAINS, spec.material.friction_deg)
    pairs, wall_contacts = sim.contact_count()
    meta.update(granulab_version=__version__, spec=spec_as_toml_dict(spec), seed=spec.cloud.seed,
                spheres=sim.spheres.count, bodies=sim.body_count(), clumps=sim.clumps.count, stress=result.mean_stress, porosity=result.porosity,
                unbalanced_force=result.unbalanced_force, radius_multiplier=result.radius_multiplier,
                steps=result.steps, seconds=result.seconds, dt=sim.dt,
                coordination_number=sim.coordination_number(), contacts=pairs + wall_contacts)
    return sim, meta
