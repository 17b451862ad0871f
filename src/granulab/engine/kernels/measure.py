"""Whole-sample measures of the state (numba only)."""

import math

from numba import njit

from .laws import HERTZ_MINDLIN, contact_constants, stiffness_at
from .wall_geometry import wall_distance


@njit(cache=True)
def unbalanced_force(force, mass, fixed, clump, cforce, cmass, cfixed, gravity, pair_force, active,
                     wall_buffer, wall_active):
    """Mean over free bodies of |F + m·g| divided by the mean over contacts of |contact force| [-].

    Bodies are the free-standing spheres (clump < 0) and the clumps (force summed over members);
    wall_buffer and wall_active are those of the (sphere, wall) candidates of the last list build.
    Returns NaN when there is no free body or no contact.
    """
    body_sum = 0.0
    bodies = 0
    for c in range(cforce.shape[0]):
        if cfixed[c]:
            continue
        fx = cforce[c, 0] + cmass[c] * gravity[0]
        fy = cforce[c, 1] + cmass[c] * gravity[1]
        fz = cforce[c, 2] + cmass[c] * gravity[2]
        body_sum += math.sqrt(fx * fx + fy * fy + fz * fz)
        bodies += 1
    for i in range(force.shape[0]):
        if fixed[i] or clump[i] >= 0:
            continue
        fx = force[i, 0] + mass[i] * gravity[0]
        fy = force[i, 1] + mass[i] * gravity[1]
        fz = force[i, 2] + mass[i] * gravity[2]
        body_sum += math.sqrt(fx * fx + fy * fy + fz * fz)
        bodies += 1
    contact_sum = 0.0
    contacts = 0
    for k in range(active.shape[0]):
        if active[k]:
            contact_sum += math.sqrt(pair_force[k, 0] ** 2 + pair_force[k, 1] ** 2 + pair_force[k, 2] ** 2)
            contacts += 1
    for c in range(wall_active.shape[0]):  # the (sphere, wall) candidates, in sphere order
        if wall_active[c]:
            contact_sum += math.sqrt(wall_buffer[c, 0] ** 2 + wall_buffer[c, 1] ** 2 + wall_buffer[c, 2] ** 2)
            contacts += 1
    if bodies == 0 or contacts == 0 or contact_sum == 0.0:
        return math.nan
    return (body_sum / bodies) / (contact_sum / contacts)


@njit(cache=True)
def kinetic_energy(vel, angvel, mass, inertia, fixed, clump, cvel, cangvel, cangmom, cmass, cfixed):
    """Σ ½·m·|v|² + ½·I·|ω|² over free-standing spheres plus Σ ½·M·|V|² + ½·L·ω over free
    clumps [J] (velocities at the last half step)."""
    e = 0.0
    for c in range(cvel.shape[0]):
        if cfixed[c]:
            continue
        v2 = cvel[c, 0] ** 2 + cvel[c, 1] ** 2 + cvel[c, 2] ** 2
        lw = cangmom[c, 0] * cangvel[c, 0] + cangmom[c, 1] * cangvel[c, 1] + cangmom[c, 2] * cangvel[c, 2]
        e += 0.5 * cmass[c] * v2 + 0.5 * lw
    for i in range(vel.shape[0]):
        if fixed[i] or clump[i] >= 0:
            continue
        v2 = vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2
        w2 = angvel[i, 0] ** 2 + angvel[i, 1] ** 2 + angvel[i, 2] ** 2
        e += 0.5 * mass[i] * v2 + 0.5 * inertia[i] * w2
    return e


@njit(cache=True)
def pair_elastic_energy(pair_force, pair_overlap, normal, stiffness, active, law):
    """Energy stored in the springs of the sphere–sphere contacts [J]: Σ ½·kn·un² + ½·|Fs|²/ks
    (linear), Σ 2/5·kno·un^(5/2) + ½·|Fs|²/(kso·√un) (Hertz–Mindlin; the normal spring's integral)."""
    e = 0.0
    share = 0.4 if law == HERTZ_MINDLIN else 0.5
    for k in range(active.shape[0]):
        if not active[k]:
            continue
        un = pair_overlap[k]
        kn, ks = stiffness_at(law, stiffness[k, 0], stiffness[k, 1], un)
        fn = kn * un
        # shear part = total force minus its normal part (F = −Fn·n − Fs)
        fx = pair_force[k, 0] + fn * normal[k, 0]
        fy = pair_force[k, 1] + fn * normal[k, 1]
        fz = pair_force[k, 2] + fn * normal[k, 2]
        e += share * kn * un * un
        if ks > 0.0:
            e += 0.5 * (fx * fx + fy * fy + fz * fz) / ks
    return e


@njit(cache=True)
def wall_contact_stiffness(materials, radius, material, pos, walls, out):
    """Sum of the tangent normal stiffness dFn/dun of each wall's contacts [N/m] into ``out``: kn
    under the linear law, 3/2·kno·√un under Hertz–Mindlin, each sphere–wall contact with the
    sphere's radius on both sides (the wall as a sphere of the same size, as the step's law
    takes it); un = r − d, d the centre's distance from the wall (wall_geometry.wall_distance)
    [m]. Over the (sphere, wall) candidates of the last build, which hold every contact.
    materials, walls: the bundles (kernels.bundles) of the step loop; radius, material, pos: the
    spheres' (per slot)."""
    law, young, poisson = materials.law, materials.young, materials.poisson
    wall_kind, wall_axis, wall_side, wall_pos, wall_centre = walls.kind, walls.axis, walls.side, walls.pos, walls.centre
    wall_material, cand_owner, cand_list, wall_active = walls.material, walls.cand_owner, walls.cand_list, walls.active
    out[:] = 0.0
    for c in range(cand_list.shape[0]):
        i = cand_owner[c]
        w = cand_list[c]
        if not wall_active[c]:
            continue
        mw, ms = wall_material[w], material[i]
        r = radius[i]
        c1, _ = contact_constants(law, young[mw], r, poisson[mw], young[ms], r, poisson[ms])
        if law == HERTZ_MINDLIN:
            un = r - wall_distance(i, w, pos, wall_kind, wall_axis, wall_side, wall_pos, wall_centre)[0]
            out[w] += 1.5 * c1 * math.sqrt(max(un, 0.0))
        else:
            out[w] += c1
