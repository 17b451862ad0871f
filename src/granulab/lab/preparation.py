"""Sample preparation: cloud → internal compaction (→ REFD, friction lowered to a target porosity)
→ a sample ready for a test.

``prepare(spec)`` does, in order: a seeded random cloud in the box or the cylinder (spheres, or
randomly oriented clumps of the spec's templates with the volume of the cloud's spheres), fixed
frictionless walls round it (the box's six, or the cylinder and its two platens), growth to the target stress with the compaction friction (or down
to a target porosity by REFD: friction lowered step by step at the same stress, see
docs/reference_study.md), optionally the wall servo to anisotropic stresses, then the particle
friction set to the test value.
"""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Callable

import numpy as np

from .. import __version__
from ..config import BYTES_PER_SPHERE, ParticlesSpec, PreparationSpec, cloud_memory, dt_factor_for, spec_as_toml_dict
from ..engine.bodies import body_diameters, build_bodies
from ..engine.model import GRAIN_MATERIAL, WALL_MATERIAL, Material, MaterialTable
from ..engine.simulation import Simulation, critical_time_step
from ..engine.state import SphereState, WallState
from ..engine.templates import ClumpTemplate, particle_a, particle_b
from ..errors import SpecError
from .cloud import make_cloud
from .clump_cloud import make_clump_cloud
from .compaction import (REFD_TOLERANCE, box_porosity, compact, densest_compaction,
                         lower_friction_to_porosity, mean_stress)
from .density import porosity_of, relative_density, void_ratio, void_ratio_at
from .servo import servo_to_stresses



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
    templates = [one(t.shape, t.b_distance, t.spheres, f"particles.mix[{k + 1}].spheres") for k, t in enumerate(spec.mix)]
    return templates, [t.fraction for t in spec.mix]


def available_memory() -> float | None:
    """Memory this process can still take without swapping [bytes] (Linux's MemAvailable, else
    the free physical pages), or None where the system does not say."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(spec: PreparationSpec, templates: list[ClumpTemplate], fractions) -> None:
    """Refuse (SpecError on cloud.count or cloud.porosity) a cloud whose sample would not fit into
    the memory available now, before anything is allocated (config.cloud_memory's estimate)."""
    cloud = spec.cloud
    available = available_memory()
    if available is None:
        return
    count = cloud.body_count()
    members = float(np.dot([t.count for t in templates], fractions) / np.sum(fractions))
    need = cloud_memory(count, members, cloud.region_box(), cloud.r_max(), cloud.r_min())
    if need > available:
        key, value = ("cloud.count", cloud.count) if cloud.count is not None else ("cloud.porosity", cloud.porosity)
        bodies = count * members * BYTES_PER_SPHERE
        fits = int(max(available - (need - bodies), 0) / (members * BYTES_PER_SPHERE))
        grid = ("; most of it is the placement grid of a box far larger than the particles: a smaller cloud.box "
                "or a larger cloud.r_mean") if need - bodies > bodies else ""
        raise SpecError(key, value, f"a sample that fits into the memory: {count:,} bodies need about {_gb(need)}, "
                                    f"{_gb(available)} is available (about {BYTES_PER_SPHERE / 1e3:g} kB per sphere "
                                    f"with its contacts{f'; at most about {fits:,} bodies here' if fits else ''}{grid})",
                        spec.source)


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def initial_simulation(spec: PreparationSpec) -> Simulation:
    """The cloud of ``spec`` between its six walls, at rest, with the compaction friction."""
    m, cloud, comp = spec.material, spec.cloud, spec.compaction
    lo, hi = np.zeros(3), np.array(cloud.region_box(), dtype=np.float64)
    cylinder = cloud.cylinder is not None
    materials = MaterialTable([Material(m.young, m.poisson, comp.friction_deg, m.density, "grains"),
                               Material(m.young, m.poisson, 0.0, 0.0, "walls")], m.contact,
                              m.rolling_resistance())
    templates, fractions = particle_templates(spec.particles)
    check_memory(spec, templates, fractions)
    clumps = None
    spheres_only = all(t.count == 1 for t in templates)
    try:
        if spheres_only:
            positions, radii = make_cloud(lo, hi, cloud.r_mean, cloud.r_rel_fuzz, count=cloud.count,
                                          porosity=cloud.porosity, seed=cloud.seed, grading=cloud.size_curve(),
                                          cylinder=cylinder)
        else:
            centres, orientations, scales, kind = make_clump_cloud(lo, hi, cloud.r_mean, cloud.r_rel_fuzz, templates,
                                                                   fractions, count=cloud.count,
                                                                   porosity=cloud.porosity, seed=cloud.seed,
                                                                   grading=cloud.size_curve(), cylinder=cylinder)
    except SpecError as exc:  # the cloud's keys, named as the spec names them, and the spec file
        raise SpecError(f"cloud.{exc.key}", exc.value, exc.allowed, exc.where or spec.source) from None
    if spheres_only:
        spheres = SphereState.create(positions, radii, materials, material_index=GRAIN_MATERIAL)
    else:
        spheres, clumps = build_bodies(centres, orientations, scales, templates, kind, materials, GRAIN_MATERIAL)
    if cylinder:  # the cloud's cylinder, about the box's vertical centre line
        walls = WallState.cylinder_cell(0.5 * hi[0], hi[2], centre=(0.5 * hi[0], 0.5 * hi[1]),
                                        material_index=WALL_MATERIAL)
    else:
        walls = WallState.box(lo, hi, material_index=WALL_MATERIAL)
    dt = dt_factor_for(comp.dt_factor, m.contact) * critical_time_step(spheres, materials)
    return Simulation(spheres, walls, materials, dt=dt, damping=comp.damping, clumps=clumps)


def grading_report(spec: PreparationSpec, sim: Simulation, growth: float) -> dict | None:
    """The grading of the prepared sample against its target, by mass (None without
    [cloud.grading]). The cloud's sizes grow by ``growth`` (the compaction's radius multiplier)
    as r_mean does, so the target is the curve × growth. ``target`` and ``sample``: d10, d30, d50,
    d60 [m], Cu, Cc; ``sieves`` [m] with the fraction passing of each; ``cut_mass_fraction``: the
    fines the curve left out."""
    from ..grading import characteristic_sizes, measured_passing

    if spec.cloud.grading is None:
        return None
    curve, cut = spec.cloud.grading.cut()
    target = curve.scaled(growth)
    sizes = body_diameters(sim.spheres, sim.clumps)
    sieves = target.sizes if len(target.sizes) <= 40 else np.geomspace(target.sizes[0], target.sizes[-1], 40)
    return dict(growth=float(growth), cut_mass_fraction=float(cut),
                target={k: float(getattr(target, k)) for k in ("d10", "d30", "d50", "d60", "cu", "cc")},
                sample=characteristic_sizes(sizes), sieves=[float(d) for d in sieves],
                target_passing=[float(p) for p in target.passing_at(sieves, "mass")],
                sample_passing=[float(p) for p in measured_passing(sizes, sieves, "mass")])


def prepare(spec: PreparationSpec, progress: Callable[[dict], None] | None = None) -> tuple[Simulation, dict]:
    """Prepare the sample of ``spec``; returns (simulation, metadata for the sample file).

    With a density target (compaction.target_porosity, target_void_ratio or
    target_relative_density, see :func:`refd_target`) the friction is then lowered by REFD
    (compaction.lower_friction_to_porosity). The metadata hold the sample's porosity and void
    ratio e = n/(1 − n), and e_max / e_min where they were measured (granulab.lab.density);
    ``steps`` and ``seconds`` are those of the sample's own compactions, ``preparation_seconds``
    the wall-clock time of all of it (the cloud, and e_min's compaction where it was measured).
    ``progress(info)`` receives compaction.compact's dicts with ``stage``: 'compaction' (the
    first, at compaction.friction_deg), 'e_min' (the frictionless compaction of a fresh cloud
    that measures e_min) or 'refd' (the friction steps)."""
    t0 = time.perf_counter()
    comp = spec.compaction
    options = dict(unbalanced_max=comp.unbalanced_max, max_steps=comp.max_steps)
    sim = initial_simulation(spec)
    meta = {}
    result = compact(sim, comp.stress, progress=_staged(progress, "compaction"), **options)
    loosest = result
    densest = _Densest(spec, dict(options, progress=_staged(progress, "e_min")),
                       keep=comp.target_relative_density == 1.0,
                       first=(sim, dataclasses.replace(result)) if comp.friction_deg == 0 else None)
    if comp.target_key() is not None:
        target = refd_target(spec, loosest.porosity, densest.porosity)
        if comp.target_relative_density == 1.0:  # the densest state itself: no friction steps to it
            sim, result = densest.state()
        else:
            result = lower_friction_to_porosity(sim, result, comp.stress, target, densest.porosity,
                                                material=GRAIN_MATERIAL, progress=_staged(progress, "refd"),
                                                **options)
            _check_reached(spec, result, sim.materials.materials[GRAIN_MATERIAL].friction_deg, target,
                           loosest.porosity, densest.porosity())
        meta["refd_friction_deg"] = sim.materials.materials[GRAIN_MATERIAL].friction_deg
    if comp.friction_deg > 0:
        meta.update(maximum_porosity=loosest.porosity, e_max=void_ratio(loosest.porosity),
                    e_max_friction_deg=comp.friction_deg)
    if densest.measured:
        meta.update(minimum_porosity=densest.porosity(), e_min=void_ratio(densest.porosity()))
    if comp.anisotropic_stress is not None:
        servo = servo_to_stresses(sim, comp.anisotropic_stress, reference_speed=comp.servo_speed,
                                  unbalanced_max=comp.unbalanced_max, max_steps=comp.max_steps)
        meta["wall_stresses"] = servo["wall_stresses"]
        result.steps += servo["steps"]
        result.seconds += servo["seconds"]
        result.mean_stress = mean_stress(sim, np.asarray(servo["wall_stresses"]))
        result.unbalanced_force = servo["unbalanced_force"]
        result.porosity = box_porosity(sim)
    meta["void_ratio"] = void_ratio(result.porosity)
    if "e_min" in meta and "e_max" in meta and meta["e_max"] > meta["e_min"]:
        meta["relative_density"] = relative_density(meta["void_ratio"], meta["e_min"], meta["e_max"])
    sim.materials.set_friction(GRAIN_MATERIAL, spec.material.friction_deg)
    grading = grading_report(spec, sim, result.radius_multiplier)
    if grading is not None:
        meta["grading"] = grading
    pairs, wall_contacts = sim.contact_count()
    meta.update(granulab_version=__version__, spec=spec_as_toml_dict(spec), seed=spec.cloud.seed,
                spheres=sim.spheres.count, bodies=sim.body_count(), clumps=sim.clumps.count, stress=result.mean_stress, porosity=result.porosity,
                unbalanced_force=result.unbalanced_force, radius_multiplier=result.radius_multiplier,
                steps=result.steps, seconds=result.seconds, preparation_seconds=time.perf_counter() - t0, dt=sim.dt,
                coordination_number=sim.coordination_number(), contacts=pairs + wall_contacts)
    return sim, meta


def _staged(progress: Callable[[dict], None] | None, stage: str) -> Callable[[dict], None] | None:
    """``progress`` with ``stage`` added to every dict it receives."""
    if progress is None:
        return None
    return lambda info: progress(dict(info, stage=stage))


class _Densest:
    """The densest state of a spec's cloud, e_min's: compacted without friction from a fresh cloud
    (the same seed) when first asked for, at most once. ``first``: the (simulation, result) of a
    first compaction that was frictionless already (it is that state); ``keep``: keep the
    simulation, to be the sample."""

    def __init__(self, spec: PreparationSpec, options: dict, keep: bool = False, first=None):
        self.spec, self.options, self.keep = spec, options, keep
        self.sim, self.result = first if first is not None else (None, None)

    @property
    def measured(self) -> bool:
        return self.result is not None

    def porosity(self) -> float:
        """The box porosity n_min [-] of the densest state."""
        if self.result is None:
            sim, self.result = densest_compaction(lambda: initial_simulation(self.spec), self.spec.compaction.stress,
                                                  material=GRAIN_MATERIAL, **self.options)
            self.sim = sim if self.keep else None
        return self.result.porosity

    def state(self) -> tuple[Simulation, object]:
        """(simulation, CompactionResult) of the densest state (with keep)."""
        self.porosity()
        return self.sim, self.result


def refd_target(spec: PreparationSpec, loosest: float, densest: Callable[[], float],
                tolerance: float = REFD_TOLERANCE) -> float:
    """The porosity n* [-] that REFD goes down to for the spec's density target, or a SpecError
    (naming the key, its value and the reachable range) for one it cannot reach.

    ``loosest``: the porosity n_max compacted at compaction.friction_deg [-]; ``densest()``: the
    frictionless n_min [-] (measured when first called: only where the target is not within the
    band of n_max, or for a relative density). target_porosity gives n* itself,
    target_void_ratio e* gives n* = e*/(1 + e*), target_relative_density Dr gives the void ratio
    e* = e_max − Dr·(e_max − e_min) with e = n/(1 − n) of n_max and n_min. A target is reachable
    within the band |n* − n| <= tolerance·n* of [n_min, n_max]."""
    comp = spec.compaction
    key = comp.target_key()
    value = getattr(comp, key)
    where = (f"by internal compaction at {comp.stress / 1e3:.4g} kPa", f"(friction {comp.friction_deg:g}°)")
    if key == "target_relative_density":
        e_min, e_max = void_ratio(densest()), void_ratio(loosest)
        if not e_max > e_min:
            raise SpecError(f"compaction.{key}", value,
                            f"a material compacted looser at friction_deg than without friction: e_max = {e_max:.3f} "
                            f"{where[1]} is not above e_min = {e_min:.3f} (friction 0) {where[0]} (a higher "
                            f"compaction.friction_deg)", spec.source)
        return porosity_of(void_ratio_at(value, e_min, e_max))
    target = value if key == "target_porosity" else porosity_of(value)
    band = tolerance * target
    if abs(target - loosest) <= band or densest() - band <= target <= loosest + band:
        return target
    if key == "target_porosity":
        allowed = f"a porosity this material reaches {where[0]}: n between {densest():.4f} (friction 0) and " \
                  f"{loosest:.4f} {where[1]}"
    else:
        allowed = f"a void ratio this material reaches {where[0]}: e between {void_ratio(densest()):.3f} " \
                  f"(friction 0) and {void_ratio(loosest):.3f} {where[1]}"
    raise SpecError(f"compaction.{key}", value, allowed, spec.source)


def _check_reached(spec: PreparationSpec, result, friction_deg: float, target: float, loosest: float,
                   densest: float) -> None:
    """A SpecError where REFD lowered the friction to zero and the sample is still looser than the
    band around a target void ratio or relative density (a compaction at zero friction after the
    loose one stays looser than the frictionless compaction of the fresh cloud; small samples):
    it gives what REFD reaches. (A target porosity ends there as before, without an error.)"""
    comp = spec.compaction
    key = comp.target_key()
    if key == "target_porosity" or friction_deg > 0 or result.porosity <= target * (1 + REFD_TOLERANCE):
        return
    e, e_min, e_max = void_ratio(result.porosity), void_ratio(densest), void_ratio(loosest)
    how = f"REFD reaches from friction {comp.friction_deg:g}° at {comp.stress / 1e3:.4g} kPa"
    if key == "target_relative_density":
        allowed = (f"a relative density {how}: at most {relative_density(e, e_min, e_max):.3f} (friction lowered to "
                   f"0, e = {e:.3f}; e_min = {e_min:.3f}, e_max = {e_max:.3f}), or 1 (the frictionless compaction "
                   f"itself)")
    else:
        allowed = (f"a void ratio {how}: down to {e:.3f} (friction lowered to 0; the frictionless compaction of the "
                   f"cloud gives e_min = {e_min:.3f}: target_relative_density = 1)")
    raise SpecError(f"compaction.{key}", getattr(comp, key), allowed, spec.source)


def time_in_all(meta: dict) -> str:
    """' (52.8 s in all, with the cloud and the frictionless compaction that measured e_min)' where a
    preparation took a second or more beyond its sample's own compactions (meta["seconds"]), else ''.
    e_min had a compaction of its own where e_max was measured too (a compaction friction above 0)."""
    total = meta.get("preparation_seconds")
    if total is None or total < meta["seconds"] + 1.0:
        return ""
    extra = "the cloud and the frictionless compaction that measured e_min" if "e_min" in meta and "e_max" in meta \
        else "the cloud"
    return f" ({total:.1f} s in all, with {extra})"
