"""Whole-sample measures of the state (numba only)."""

import math

from numba import njit


@njit(cache=True)
def unbalanced_force(force, mass, fixed, gravity, pair_force, active, wall_buffer, wall_active):
    """Mean over free spheres of |F + m·g| divided by the mean over contacts of |contact force| [-].

    Returns NaN when there is no free sphere or no contact.
    """
    body_sum = 0.0
    bodies = 0
    for i in range(force.shape[0]):
        if fixed[i]:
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
    for i in range(wall_active.shape[0]):
        for w in range(wall_active.shape[1]):
            if wall_active[i, w]:
                contact_sum += math.sqrt(wall_buffer[i, w, 0] ** 2 + wall_buffer[i, w, 1] ** 2 + wall_buffer[i, w, 2] ** 2)
                contacts += 1
    if bodies == 0 or contacts == 0 or contact_sum == 0.0:
        return math.nan
    return (body_sum / bodies) / (contact_sum / contacts)


@njit(cache=True)
def kinetic_energy(vel, angvel, mass, inertia, fixed):
    """Σ ½·m·|v|² + ½·I·|ω|² over free spheres [J] (velocities at the last half step)."""
    e = 0.0
    for i in range(vel.shape[0]):
        if fixed[i]:
            continue
        v2 = vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2
        w2 = angvel[i, 0] ** 2 + angvel[i, 1] ** 2 + angvel[i, 2] ** 2
        e += 0.5 * mass[i] * v2 + 0.5 * inertia[i] * w2
    return e


@njit(cache=True)
def pair_elastic_energy(pair_force, pair_overlap, normal, stiffness, active):
    """Energy stored in the springs of the sphere–sphere contacts, Σ ½·kn·un² + ½·|Fs|²/ks [J]."""
    e = 0.0
    for k in range(active.shape[0]):
        if not active[k]:
            continue
        kn, ks = stiffness[k, 0], stiffness[k, 1]
        un = pair_overlap[k]
        fn = kn * un
        # shear part = total force minus its normal part (F = −Fn·n − Fs)
        fx = pair_force[k, 0] + fn * normal[k, 0]
        fy = pair_force[k, 1] + fn * normal[k, 1]
        fz = pair_force[k, 2] + fn * normal[k, 2]
        e += 0.5 * kn * un * un
        if ks > 0.0:
            e += 0.5 * (fx * fx + fy * fy + fz * fz) / ks
    return e
