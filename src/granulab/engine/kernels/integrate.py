"""Leapfrog integration with Cundall damping, per body (numba only).

Velocities live at half steps. For a free sphere with force F, torque T, mass m, inertia I:

    a = F/m + g,    a_i ← a_i·(1 − λ·sign(a_i·(v_i + a_i·dt/2)))    (same for α = T/I, ω)
    v ← v + dt·a,   x ← x + v·dt,   ω ← ω + dt·α,   q ← rot(|ω|·dt, ω/|ω|)·q

A fixed body keeps its velocity (set from outside) and is only moved: x ← x + v·dt.
"""

import math

from numba import njit

from . import FASTMATH
from .laws import damp


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def rotate_orientation(ori, i, wx, wy, wz, dt):
    """q ← rot(|ω|·dt about ω/|ω|)·q, then renormalise q (w, x, y, z order).

    The rotation quaternion is (cos h, sin h·ω/|ω|) with h = |ω|·dt/2. For the tiny angles of a
    DEM step (h < 1e-2) sin h/|ω| and cos h come from their Taylor series, which is exact to double
    precision there (the remainder is below 1e-17) and needs neither sqrt nor division.
    """
    w2 = wx * wx + wy * wy + wz * wz
    qw, qx, qy, qz = ori[i, 0], ori[i, 1], ori[i, 2], ori[i, 3]
    if w2 != 0.0:
        h2 = 0.25 * dt * dt * w2
        if h2 < 1e-4:
            # sin(h)/|ω| and cos(h); constants as reciprocals (a division by 6 is not a multiplication)
            k = 0.5 * dt * (1.0 - h2 * (1 / 6) * (1.0 - h2 * (1 / 20) * (1.0 - h2 * (1 / 42))))
            c = 1.0 - h2 * 0.5 * (1.0 - h2 * (1 / 12) * (1.0 - h2 * (1 / 30) * (1.0 - h2 * (1 / 56))))
        else:
            w = math.sqrt(w2)
            k = math.sin(0.5 * w * dt) / w
            c = math.cos(0.5 * w * dt)
        ux, uy, uz = k * wx, k * wy, k * wz
        qw, qx, qy, qz = (c * qw - ux * qx - uy * qy - uz * qz,
                          c * qx + ux * qw + uy * qz - uz * qy,
                          c * qy - ux * qz + uy * qw + uz * qx,
                          c * qz + ux * qy - uy * qx + uz * qw)
    # |q|² stays within round-off of 1, where one Newton step 1/sqrt(x) ≈ (3 − x)/2 is exact to 1e-30
    inv_norm = 0.5 * (3.0 - (qw * qw + qx * qx + qy * qy + qz * qz))
    ori[i, 0], ori[i, 1], ori[i, 2], ori[i, 3] = qw * inv_norm, qx * inv_norm, qy * inv_norm, qz * inv_norm


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def leapfrog_sphere(i, dt, damping, gx, gy, gz, fx, fy, fz, tx, ty, tz,
                    pos, vel, angvel, ori, inv_mass, inv_inertia, fixed):
    """Advance sphere i by one step from its force (fx, fy, fz) and torque (tx, ty, tz).

    inv_mass and inv_inertia are 1/m and 1/I per sphere.
    """
    if not fixed[i]:
        # F·(1/m) differs from F/m by at most one rounding; the reciprocals are computed per run
        inv_m = inv_mass[i]
        ax = damp(fx * inv_m + gx, vel[i, 0], dt, damping)
        ay = damp(fy * inv_m + gy, vel[i, 1], dt, damping)
        az = damp(fz * inv_m + gz, vel[i, 2], dt, damping)
        vel[i, 0] += dt * ax
        vel[i, 1] += dt * ay
        vel[i, 2] += dt * az
        inv_i = inv_inertia[i]
        bx = damp(tx * inv_i, angvel[i, 0], dt, damping)
        by = damp(ty * inv_i, angvel[i, 1], dt, damping)
        bz = damp(tz * inv_i, angvel[i, 2], dt, damping)
        angvel[i, 0] += dt * bx
        angvel[i, 1] += dt * by
        angvel[i, 2] += dt * bz
    pos[i, 0] += vel[i, 0] * dt
    pos[i, 1] += vel[i, 1] * dt
    pos[i, 2] += vel[i, 2] * dt
    rotate_orientation(ori, i, angvel[i, 0], angvel[i, 1], angvel[i, 2], dt)
