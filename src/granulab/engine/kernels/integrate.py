"""Leapfrog integration with Cundall damping, per body (numba only).

Velocities live at half steps. For a free sphere with force F, torque T, mass m, inertia I:

    a = F/m + g,    a_i ← a_i·(1 − λ·sign(a_i·(v_i + a_i·dt/2)))    (same for α = T/I, ω)
    v ← v + dt·a,   x ← x + v·dt,   ω ← ω + dt·α,   q ← rot(|ω|·dt, ω/|ω|)·q

A fixed body keeps its velocity (set from outside) and is only moved: x ← x + v·dt.
"""

import math

from numba import njit

from .laws import damp


@njit(cache=True, inline="always")
def _sin_cos_half(angle):
    """(sin(angle/2), cos(angle/2)); Taylor series to full double precision for the tiny angles of
    a DEM step (|angle| < 2e-2 leaves a remainder below 1e-17), libm otherwise."""
    h = 0.5 * angle
    if h < 1e-2:
        h2 = h * h
        s = h * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0)))
        c = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0 * (1.0 - h2 / 56.0)))
        return s, c
    return math.sin(h), math.cos(h)


@njit(cache=True, inline="always")
def rotate_orientation(ori, i, wx, wy, wz, dt):
    """q ← rot(|ω|·dt about ω)·q, then normalise q (w, x, y, z order)."""
    w2 = wx * wx + wy * wy + wz * wz
    qw, qx, qy, qz = ori[i, 0], ori[i, 1], ori[i, 2], ori[i, 3]
    if w2 != 0.0:
        w = math.sqrt(w2)
        s, c = _sin_cos_half(w * dt)
        ux, uy, uz = s * (wx / w), s * (wy / w), s * (wz / w)
        qw, qx, qy, qz = (c * qw - ux * qx - uy * qy - uz * qz,
                          c * qx + ux * qw + uy * qz - uz * qy,
                          c * qy - ux * qz + uy * qw + uz * qx,
                          c * qz + ux * qy - uy * qx + uz * qw)
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    ori[i, 0], ori[i, 1], ori[i, 2], ori[i, 3] = qw / norm, qx / norm, qy / norm, qz / norm


@njit(cache=True, inline="always")
def leapfrog_sphere(i, dt, damping, gx, gy, gz, fx, fy, fz, tx, ty, tz,
                    pos, vel, angvel, ori, mass, inertia, fixed):
    """Advance sphere i by one step from its force (fx, fy, fz) and torque (tx, ty, tz)."""
    if not fixed[i]:
        m = mass[i]
        ax = damp(fx / m + gx, vel[i, 0], dt, damping)
        ay = damp(fy / m + gy, vel[i, 1], dt, damping)
        az = damp(fz / m + gz, vel[i, 2], dt, damping)
        vel[i, 0] += dt * ax
        vel[i, 1] += dt * ay
        vel[i, 2] += dt * az
        moment = inertia[i]
        bx = damp(tx / moment, angvel[i, 0], dt, damping)
        by = damp(ty / moment, angvel[i, 1], dt, damping)
        bz = damp(tz / moment, angvel[i, 2], dt, damping)
        angvel[i, 0] += dt * bx
        angvel[i, 1] += dt * by
        angvel[i, 2] += dt * bz
    pos[i, 0] += vel[i, 0] * dt
    pos[i, 1] += vel[i, 1] * dt
    pos[i, 2] += vel[i, 2] * dt
    rotate_orientation(ori, i, angvel[i, 0], angvel[i, 1], angvel[i, 2], dt)
