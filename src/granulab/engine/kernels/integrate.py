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
def accelerate(vel, i, dt, damping, fx, fy, fz, inv_m, gx, gy, gz):
    """v_i ← v_i + dt·a with a = F/m + g Cundall-damped per component (body i of ``vel``)."""
    # F·(1/m) differs from F/m by at most one rounding; the reciprocals are computed per run
    ax = damp(fx * inv_m + gx, vel[i, 0], dt, damping)
    ay = damp(fy * inv_m + gy, vel[i, 1], dt, damping)
    az = damp(fz * inv_m + gz, vel[i, 2], dt, damping)
    vel[i, 0] += dt * ax
    vel[i, 1] += dt * ay
    vel[i, 2] += dt * az


# Takes arrays, not bundles: it runs inside a prange loop, where numba loses writes made through a
# named tuple's field (see engine.kernels.bundles); inlined, its arguments cost nothing.
@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def leapfrog_sphere(i, dt, damping, gx, gy, gz, fx, fy, fz, tx, ty, tz,
                    pos, vel, angvel, ori, inv_mass, inv_inertia, fixed):
    """Advance sphere i by one step from its force (fx, fy, fz) and torque (tx, ty, tz).

    inv_mass and inv_inertia are 1/m and 1/I per sphere.
    """
    if not fixed[i]:
        accelerate(vel, i, dt, damping, fx, fy, fz, inv_mass[i], gx, gy, gz)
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


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def rotate_vector(qw, qx, qy, qz, vx, vy, vz):
    """R(q)·v for a unit quaternion q (w, x, y, z): v + w·t + q⃗ × t with t = 2·q⃗ × v."""
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (vx + qw * tx + (qy * tz - qz * ty),
            vy + qw * ty + (qz * tx - qx * tz),
            vz + qw * tz + (qx * ty - qy * tx))


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def quaternion_rate(qw, qx, qy, qz, wx, wy, wz):
    """dq/dt = ½·q ⊗ (0, ω_b) for the angular velocity ω_b in the body frame."""
    return (0.5 * (-qx * wx - qy * wy - qz * wz),
            0.5 * (qw * wx - qz * wy + qy * wz),
            0.5 * (qz * wx + qw * wy - qx * wz),
            0.5 * (-qy * wx + qx * wy + qw * wz))


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def aspherical_rotate(c, dt, mx, my, mz, ori, angmom, angvel, inertia):
    """One step of the rotation of a rigid body with principal moments I (Fincham 1992, as Yade's
    NewtonIntegrator with exactAsphericalRot does it):

        A = R(q)ᵀ;  ω_b(n) = A·(L + dt/2·M) / I;  q(n+½) = q + dt/2·q̇(ω_b(n), q)
        L ← L + dt·M;  ω_b(n+½) = A·L / I;  q ← q + dt·q̇(ω_b(n+½), q(n+½));  ω = R(q)·ω_b(n+½)

    then q is normalised. L and ω are global; M is the (damped) torque about the centre of mass.
    """
    qw, qx, qy, qz = ori[c, 0], ori[c, 1], ori[c, 2], ori[c, 3]
    ix, iy, iz = inertia[c, 0], inertia[c, 1], inertia[c, 2]
    # A·v = R(q*)·v
    lx, ly, lz = rotate_vector(qw, -qx, -qy, -qz, angmom[c, 0] + 0.5 * dt * mx, angmom[c, 1] + 0.5 * dt * my,
                               angmom[c, 2] + 0.5 * dt * mz)
    dw, dx, dy, dz = quaternion_rate(qw, qx, qy, qz, lx / ix, ly / iy, lz / iz)
    hw, hx, hy, hz = qw + 0.5 * dt * dw, qx + 0.5 * dt * dx, qy + 0.5 * dt * dy, qz + 0.5 * dt * dz
    angmom[c, 0] += dt * mx
    angmom[c, 1] += dt * my
    angmom[c, 2] += dt * mz
    # L(n+½) into the body frame of q(n+½) (Yade uses q(n) here, which makes the scheme first order)
    h = 1.0 / math.sqrt(hw * hw + hx * hx + hy * hy + hz * hz)
    lx, ly, lz = rotate_vector(hw * h, -hx * h, -hy * h, -hz * h, angmom[c, 0], angmom[c, 1], angmom[c, 2])
    bx, by, bz = lx / ix, ly / iy, lz / iz
    dw, dx, dy, dz = quaternion_rate(hw, hx, hy, hz, bx, by, bz)
    qw, qx, qy, qz = qw + dt * dw, qx + dt * dx, qy + dt * dy, qz + dt * dz
    angvel[c, 0], angvel[c, 1], angvel[c, 2] = rotate_vector(qw, qx, qy, qz, bx, by, bz)
    inv_norm = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    ori[c, 0], ori[c, 1], ori[c, 2], ori[c, 3] = qw * inv_norm, qx * inv_norm, qy * inv_norm, qz * inv_norm


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def damp_torque(torque, angvel, damping):
    """Cundall damping of one torque component for the aspherical integrator (Yade damps the
    torque there, first order): M·(1 − λ·sign(M·ω))."""
    p = torque * angvel
    sign = (1.0 if p > 0.0 else 0.0) - (1.0 if p < 0.0 else 0.0)
    return torque * (1 - damping * sign)


# Takes arrays, not bundles: it runs inside a prange loop, where numba loses writes made through a
# named tuple's field (see engine.kernels.bundles); inlined, its arguments cost nothing.
@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def leapfrog_clump(c, dt, damping, gx, gy, gz, member_start, members,
                   cpos, cvel, cangvel, cangmom, cori, inv_cmass, cinertia, cfixed, cforce, ctorque,
                   pos, vel, angvel, force, torque, offset):
    """Sum the members' forces and torques onto clump c (torque about its centre of mass),
    advance the clump one step, and move its members rigidly with it:

        F = Σ f_m,  M = Σ (t_m + (x_m − X) × f_m);  x_m = X + R(q)·offset_m,
        v_m = V + ω × (x_m − X),  ω_m = ω.
    """
    fx = fy = fz = tx = ty = tz = 0.0
    X, Y, Z = cpos[c, 0], cpos[c, 1], cpos[c, 2]
    for k in range(member_start[c], member_start[c + 1]):
        i = members[k]
        f0, f1, f2 = force[i, 0], force[i, 1], force[i, 2]
        rx, ry, rz = pos[i, 0] - X, pos[i, 1] - Y, pos[i, 2] - Z
        fx += f0
        fy += f1
        fz += f2
        tx += torque[i, 0] + (ry * f2 - rz * f1)
        ty += torque[i, 1] + (rz * f0 - rx * f2)
        tz += torque[i, 2] + (rx * f1 - ry * f0)
    cforce[c, 0], cforce[c, 1], cforce[c, 2] = fx, fy, fz
    ctorque[c, 0], ctorque[c, 1], ctorque[c, 2] = tx, ty, tz
    if not cfixed[c]:
        accelerate(cvel, c, dt, damping, fx, fy, fz, inv_cmass[c], gx, gy, gz)
        mx = damp_torque(tx, cangvel[c, 0], damping)
        my = damp_torque(ty, cangvel[c, 1], damping)
        mz = damp_torque(tz, cangvel[c, 2], damping)
        aspherical_rotate(c, dt, mx, my, mz, cori, cangmom, cangvel, cinertia)
    else:
        rotate_orientation(cori, c, cangvel[c, 0], cangvel[c, 1], cangvel[c, 2], dt)
    cpos[c, 0] += cvel[c, 0] * dt
    cpos[c, 1] += cvel[c, 1] * dt
    cpos[c, 2] += cvel[c, 2] * dt
    qw, qx, qy, qz = cori[c, 0], cori[c, 1], cori[c, 2], cori[c, 3]
    wx, wy, wz = cangvel[c, 0], cangvel[c, 1], cangvel[c, 2]
    for k in range(member_start[c], member_start[c + 1]):
        i = members[k]
        rx, ry, rz = rotate_vector(qw, qx, qy, qz, offset[i, 0], offset[i, 1], offset[i, 2])
        pos[i, 0], pos[i, 1], pos[i, 2] = cpos[c, 0] + rx, cpos[c, 1] + ry, cpos[c, 2] + rz
        vel[i, 0] = cvel[c, 0] + (wy * rz - wz * ry)
        vel[i, 1] = cvel[c, 1] + (wz * rx - wx * rz)
        vel[i, 2] = cvel[c, 2] + (wx * ry - wy * rx)
        angvel[i, 0], angvel[i, 1], angvel[i, 2] = wx, wy, wz
