"""Internal compaction: grow the particles between fixed, frictionless walls (the six of a box, or
a cylinder and its two platens) until the mean stress reaches the target and the sample is static.

Every ``interval`` steps the mean stress σ = (σx + σy + σz)/3, each axis's the mean over its
walls of |F·n| / A (A the face area; a cylinder's radial stress counts across both of its
cross axes, mean_stress), is compared with the target σ*, and all radii are multiplied by

    m = 1 + clip((σ* − σ)/σ*, −1, 1) · (max_multiplier − 1) · interval

(so at most ``max_multiplier`` per step, as Yade's TriaxialStressController grows them), with
``scale_radii``'s rule: radius ×m, mass ×m³, inertia ×m⁵, contact stiffness ×m. Close to the target
(within 10 %) the rate drops to ``final_max_multiplier``. It stops when |σ − σ*| < tolerance·σ* and
the unbalanced force is below ``unbalanced_max``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..engine.bodies import solid_volume
from ..engine.simulation import Simulation
from ..engine.state import CYLINDER, WallState
from ..errors import SimulationError, SpecError


def wall_area(walls: WallState, w: int, extent: np.ndarray) -> float:
    """Area of the sample's face on wall w [m²] for a sample of sizes ``extent`` (x, y, z) [m]: a
    plane's is the product of the sizes along the other two axes; a cylinder's is its lateral
    surface 2π·R·h, h the size along its axis and πR² the product of the other two (WallState.extent)."""
    a = walls.axis[w]
    across = float(np.prod([extent[b] for b in range(3) if b != a]))
    if walls.kind[w] == CYLINDER:
        return 2.0 * math.pi * math.sqrt(across / math.pi) * float(extent[a])
    return across


def wall_stresses(sim: Simulation, extent: np.ndarray | None = None) -> np.ndarray:
    """Normal stress on each wall [Pa], compression positive: |F·n| / (area between the others)
    for a plane, the outward normal force over the lateral surface 2π·R·h for a cylinder
    (wall_area); ``extent``: the sample's sizes (x, y, z) [m] when the walls are not all rigid
    (default: the distances between the walls)."""
    w = sim.walls
    extent = w.extent() if extent is None else extent
    stresses = np.empty(w.count)
    for k in range(w.count):
        push = w.normal_force[k] if w.kind[k] == CYLINDER else abs(w.force[k, w.axis[k]])
        stresses[k] = push / wall_area(w, k, extent)
    return stresses


def mean_stress(sim: Simulation, stresses: np.ndarray | None = None) -> float:
    """The sample's mean stress p = (σx + σy + σz)/3 [Pa] from its walls' stresses (default:
    wall_stresses): each axis's stress is the mean of its walls'; a cylinder's radial stress σr
    is both across its axis (p = (σz + 2σr)/3)."""
    w = sim.walls
    stresses = wall_stresses(sim) if stresses is None else stresses
    per_axis = []
    for a in range(3):
        on = [k for k in range(w.count) if (w.kind[k] == CYLINDER and w.axis[k] != a) or
              (w.kind[k] != CYLINDER and w.axis[k] == a)]
        per_axis.append(float(np.mean(stresses[on])))
    return float(np.mean(per_axis))


@dataclass
class CompactionResult:
    """Where the compaction ended: steps, mean wall stress [Pa], unbalanced force [-], porosity
    of the box [-] (overlaps between particles ignored), the total radius multiplier and the wall-clock time [s]."""

    steps: int
    mean_stress: float
    unbalanced_force: float
    porosity: float
    radius_multiplier: float
    seconds: float


# REFD's band around a target porosity n*: |n − n*| <= REFD_TOLERANCE·n* [-]
REFD_TOLERANCE = 0.005


def box_porosity(sim: Simulation) -> float:
    """1 − (particle volume) / volume between the walls [-] (a box, or a cylinder between its
    platens): free-standing spheres 4/3·π·r³ and clumps with their members' overlaps counted
    once; overlaps between particles are ignored."""
    volume = sim.walls.enclosed_volume()
    return 1.0 - solid_volume(sim.spheres, sim.clumps) / volume


def compact(sim: Simulation, target_stress: float, unbalanced_max: float = 0.03, tolerance: float = 0.01,
            max_multiplier: float | None = None, final_max_multiplier: float | None = None,
            interval: int = 10, max_steps: int = 2_000_000,
            progress: Callable[[dict], None] | None = None, progress_every: int = 1000) -> CompactionResult:
    """Grow the spheres of ``sim`` (six walls, at rest) to ``target_stress`` [Pa]; see the module doc.

    max_multiplier defaults to 1 + 2e4/E and final_max_multiplier to 1 + 2e3/E (Yade's reference
    set-up), with E the particles' largest Young parameter.
    ``progress(info)`` is called every ``progress_every`` steps with step, stress, unbalanced force,
    porosity and steps/s. Raises SimulationError after ``max_steps``.
    """
    if not (math.isfinite(target_stress) and target_stress > 0):
        raise SpecError("target_stress", target_stress, "an isotropic stress > 0 Pa")
    if not (0 < unbalanced_max < 1):
        raise SpecError("unbalanced_max", unbalanced_max, "a threshold in (0, 1), e.g. 0.03")
    if not (isinstance(interval, int) and interval >= 1):
        raise SpecError("interval", interval, "a whole number of steps >= 1")
    young = float(np.max(sim.materials.young[sim.spheres.material]))
    if max_multiplier is None:
        max_multiplier = 1.0 + 2e4 / young
    if final_max_multiplier is None:
        final_max_multiplier = 1.0 + 2e3 / young
    t0 = time.perf_counter()
    start = sim.step
    total = 1.0
    last_report = sim.step
    while True:
        sim.run(interval)
        sigma = mean_stress(sim)
        error = (target_stress - sigma) / target_stress
        if abs(error) < tolerance:
            unbalanced = sim.unbalanced_force()
            if unbalanced < unbalanced_max:
                break
        rate = (final_max_multiplier if abs(error) < 0.1 else max_multiplier) - 1.0
        m = 1.0 + max(-1.0, min(1.0, error)) * rate * interval
        sim.scale_radii(m)
        total *= m
        if progress is not None and sim.step - last_report >= progress_every:
            last_report = sim.step
            elapsed = time.perf_counter() - t0
            progress(dict(step=sim.step - start, stress=sigma, unbalanced=sim.unbalanced_force(),
                          porosity=box_porosity(sim), steps_per_s=(sim.step - start) / elapsed))
        if sim.step - start >= max_steps:
            raise SimulationError(f"compaction did not converge in {max_steps} steps: mean wall stress "
                                  f"{sigma:.4g} Pa for a target of {target_stress:.4g} Pa, unbalanced force "
                                  f"{sim.unbalanced_force():.3g} (raise max_steps, or the damping)")
    return CompactionResult(steps=sim.step - start, mean_stress=sigma, unbalanced_force=unbalanced,
                            porosity=box_porosity(sim), radius_multiplier=total,
                            seconds=time.perf_counter() - t0)


def compact_to_porosity(sim: Simulation, target_stress: float, target_porosity: float,
                        minimum_porosity: float | Callable[[], float], material: int = 0,
                        tolerance: float = REFD_TOLERANCE, **compact_options) -> CompactionResult:
    """Reach a target porosity at the target stress by lowering friction: REFD, Radius Expansion
    with Friction Decrease (Tong et al. 2012; docs/reference_study.md).

    The sample is compacted with material ``material``'s current friction (high: a loose packing),
    then tan φ is lowered step by step, re-compacting at the same stress each time, until the box
    porosity is within ``tolerance`` (relative, default 0.5 %) of the target. ``minimum_porosity``
    is the densest the sample can get (compaction at zero friction, see :func:`minimum_porosity`),
    or a function without arguments that measures it: it is called only where it is needed (not
    when the first compaction is already within the band). A target outside [minimum, porosity at
    the starting friction] is a SpecError that gives the reachable range. See
    :func:`lower_friction_to_porosity` for the steps that follow the first compaction.
    """
    result = compact(sim, target_stress, **compact_options)
    loosest = result.porosity
    band = tolerance * target_porosity
    densest = _lazy(minimum_porosity)
    if not (abs(target_porosity - loosest) <= band or densest() - band <= target_porosity <= loosest + band):
        raise SpecError("target_porosity", target_porosity,
                        f"a porosity this sample can reach at {target_stress:.4g} Pa: between {densest():.4f} "
                        f"(zero friction) and {loosest:.4f} (friction "
                        f"{sim.materials.materials[material].friction_deg:g}°)")
    return lower_friction_to_porosity(sim, result, target_stress, target_porosity, densest, material, tolerance,
                                      **compact_options)


def _lazy(value: float | Callable[[], float]) -> Callable[[], float]:
    """A function giving ``value`` (a number, or a function measuring it, called at most once)."""
    if not callable(value):
        return lambda: value
    cache = []

    def get() -> float:
        if not cache:
            cache.append(float(value()))
        return cache[0]
    return get


def lower_friction_to_porosity(sim: Simulation, result: CompactionResult, target_stress: float,
                               target_porosity: float, minimum_porosity: float | Callable[[], float],
                               material: int = 0, tolerance: float = REFD_TOLERANCE,
                               **compact_options) -> CompactionResult:
    """The REFD steps after the first compaction: ``sim`` was compacted to ``target_stress`` [Pa]
    with material ``material``'s current friction (``result``, the loosest state); tan φ is lowered
    step by step, re-compacting at the same stress each time, until the box porosity n is within
    the band |n − n*| <= tolerance·n* of ``target_porosity`` n*. ``minimum_porosity``: as in
    :func:`compact_to_porosity` (needed only where n is above the band).

    The share of the porosity range still to go, (n − n*)/(n − n_min), sets the size of each step
    (tan φ × 0.7, 0.9 or 0.97). A step that overshoots (porosity below the band: compaction cannot
    be undone) is taken back — the state before it is restored — and retried halfway, so tan φ is
    bracketed between a value that leaves the sample too loose and one that makes it too dense.
    Where the porosity jumps across the band at a friction change too small to resolve (a small
    sample collapsing), the result is the closer of the states on either side. The returned
    result counts the steps and seconds of the first compaction and of every step.
    """
    import copy

    densest = _lazy(minimum_porosity)
    band = tolerance * target_porosity
    steps, seconds = result.steps, result.seconds
    hi = math.tan(math.radians(sim.materials.materials[material].friction_deg))  # leaves the sample too loose
    lo = 0.0                                                                    # makes it too dense
    best = None  # the closest state below the band, if a step overshot
    while result.porosity > target_porosity + band and hi - lo > 1e-4 * max(hi, 1e-3):
        # the share of the remaining porosity range still to go sets the size of the step
        left = (result.porosity - target_porosity) / max(result.porosity - densest(), 1e-12)
        factor = 0.7 if left > 0.5 else (0.9 if left > 0.2 else 0.97)
        trial = max(hi * factor, 0.5 * (lo + hi)) if lo > 0 else hi * factor
        if trial < 1e-4:
            trial = 0.0
        saved = copy.deepcopy(sim)
        sim.materials.set_friction(material, math.degrees(math.atan(trial)))
        attempt = compact(sim, target_stress, **compact_options)
        steps += attempt.steps
        seconds += attempt.seconds
        if attempt.porosity < target_porosity - band and trial > 0:
            if best is None or target_porosity - attempt.porosity < best[0]:
                best = (target_porosity - attempt.porosity, copy.deepcopy(sim), attempt)
            sim.__dict__.update(saved.__dict__)  # overshoot: back to the state before this step
            lo = trial
        else:
            hi, result = trial, attempt
            if trial == 0.0:
                break  # as dense as friction allows
    # a sample whose porosity jumps across the band (a collapse at a small friction change:
    # small samples) ends in the closer of the two states around the target
    if best is not None and result.porosity - target_porosity > best[0]:
        sim.__dict__.update(best[1].__dict__)
        result = best[2]
    result.steps, result.seconds = steps, seconds
    return result


def minimum_porosity(build: Callable[[], Simulation], target_stress: float, material: int = 0,
                     **compact_options) -> float:
    """The densest porosity of a sample at ``target_stress``: ``build()`` makes a fresh simulation
    of the same cloud, which is compacted with material ``material``'s friction set to zero."""
    return densest_compaction(build, target_stress, material, **compact_options)[1].porosity


def densest_compaction(build: Callable[[], Simulation], target_stress: float, material: int = 0,
                       **compact_options) -> tuple[Simulation, CompactionResult]:
    """The densest state of a sample at ``target_stress`` [Pa]: ``build()`` makes a fresh
    simulation of the same cloud, compacted with material ``material``'s friction set to zero;
    returns (that simulation, its CompactionResult)."""
    sim = build()
    sim.materials.set_friction(material, 0.0)
    return sim, compact(sim, target_stress, **compact_options)
