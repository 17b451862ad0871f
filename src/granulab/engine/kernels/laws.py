"""The frictional contact laws, as small functions the loops inline (numba only).

Two normal laws share one shear-force history. LINEAR is Yade's ``Law2_ScGeom_FrictPhys_CundallStrack``
(kn, ks constant, set when the contact forms); HERTZ_MINDLIN is Yade's ``Law2_ScGeom_MindlinPhys_Mindlin``
without viscous damping or adhesion (kn = kno·√un secant, ks = kso·√un tangent, kno and kso set when
the contact forms). Both follow ``ScGeom``'s shear-force rotation, in Yade's order of floating-point
operations, so that the codes give the same forces to round-off:

1. normal force  Fn = kn·un·n   (linear: kn constant; Hertz: kn = kno·√un, so Fn = kno·un^(3/2))   [N]
2. rotation of the stored shear force Fs (old normal n0, new normal n):
   Fs ← Fs − Fs × (n0 × n);  Fs ← Fs − Fs × (θ·n0),  θ = dt/2·n0·(ω1 + ω2)   (twist term)
3. increment     Fs ← Fs − ks·Δus, Δus = dt·(vrel − (n·vrel)·n)  (tangential part; Hertz: ks = kso·√un)
4. Coulomb cap   if |Fs|² > |Fn|²·tan²φ:  Fs ← Fs·|Fn|·tanφ/|Fs|
5. the force on body 1 is  F = −Fn − Fs  (body 2 gets −F); both get the torque (r − un/2)·n × F.

Vectors travel as three floats; every function returns tuples so that LLVM keeps them in registers.
"""

import math

from numba import njit

from . import FASTMATH

LINEAR, HERTZ_MINDLIN = 0, 1  # the normal law of a simulation (bundles.Materials.law)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def cross(ax, ay, az, bx, by, bz):
    """a × b."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def pair_stiffness(young1, radius1, poisson1, young2, radius2, poisson2):
    """(kn, ks) [N/m] of a contact by the FrictPhys harmonic-mean rule (see engine.model)."""
    kna = young1 * radius1
    knb = young2 * radius2
    ksa = kna * poisson1
    ksb = knb * poisson2
    kn = 2 * kna * knb / (kna + knb)
    den = ksa + ksb
    ks = 2 * ksa * ksb / den if den > 0.0 else 0.0
    return kn, ks


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def hertz_constants(young1, radius1, poisson1, young2, radius2, poisson2):
    """(kno [N/m^1.5], kso [N/m^1.5]) of a Hertz–Mindlin contact, Yade's MindlinPhys rule:

        E* = E1·E2 / ((1 − ν1²)·E2 + (1 − ν2²)·E1),   R* = r1·r2/(r1 + r2)
        kno = 4/3·E*·√R*,   kso = 2·√(4·R*)·G/(2 − ν),   G = (G1 + G2)/2, Gi = Ei/(2·(1 + νi)), ν = (ν1 + ν2)/2

    E is Young's modulus [Pa] and ν Poisson's ratio [-] here; both radii are the sphere's against a
    wall (R* = r/2, as Yade has it). Fn = kno·un^(3/2) and ks = kso·√un = 4·G·a/(2 − ν), with
    a = √(R*·un) the contact radius."""
    g1 = young1 / (2 * (1 + poisson1))
    g2 = young2 / (2 * (1 + poisson2))
    g = (g1 + g2) / 2
    nu = (poisson1 + poisson2) / 2
    e_star = young1 * young2 / ((1.0 - poisson1 * poisson1) * young2 + (1.0 - poisson2 * poisson2) * young1)
    r_star = radius1 * radius2 / (radius1 + radius2)
    return 4.0 / 3.0 * e_star * math.sqrt(r_star), 2 * math.sqrt(4 * r_star) * g / (2 - nu)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def contact_constants(law, young1, radius1, poisson1, young2, radius2, poisson2):
    """What a contact keeps from its formation: (kn, ks) [N/m] of the linear law, (kno, kso) of Hertz–Mindlin."""
    if law == HERTZ_MINDLIN:
        return hertz_constants(young1, radius1, poisson1, young2, radius2, poisson2)
    return pair_stiffness(young1, radius1, poisson1, young2, radius2, poisson2)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def stiffness_at(law, c1, c2, un):
    """(kn, ks) [N/m] at overlap un from the contact's constants: the constants themselves for the
    linear law; (kno·√un, kso·√un) for Hertz–Mindlin (kn secant, so that Fn = kn·un; ks tangent)."""
    if law == HERTZ_MINDLIN:
        root = math.sqrt(un)
        return c1 * root, c2 * root
    return c1, c2


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def rotate_shear(fx, fy, fz, ox, oy, oz, tx, ty, tz):
    """Rotate the shear force with the contact: Fs − Fs×o, then − Fs×t (o = n0×n, t = θ·n0)."""
    cx, cy, cz = cross(fx, fy, fz, ox, oy, oz)
    fx, fy, fz = fx - cx, fy - cy, fz - cz
    cx, cy, cz = cross(fx, fy, fz, tx, ty, tz)
    return fx - cx, fy - cy, fz - cz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def tangential(vx, vy, vz, nx, ny, nz):
    """v − (n·v)·n: the part of v in the contact plane."""
    vn = nx * vx + ny * vy + nz * vz
    return vx - vn * nx, vy - vn * ny, vz - vn * nz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def coulomb_cap(fx, fy, fz, fnx, fny, fnz, tan_phi):
    """Scale Fs back onto the Coulomb limit |Fs| ≤ |Fn|·tanφ (sliding keeps the cap).

    Branch-free (sticking and sliding contacts are mixed at random): the ratio is computed always
    and replaced by 1 (an exact no-op) for sticking contacts.
    """
    max_fs2 = (fnx * fnx + fny * fny + fnz * fnz) * (tan_phi * tan_phi)
    fs2 = fx * fx + fy * fy + fz * fz
    ratio = math.sqrt(max_fs2) / math.sqrt(fs2 if fs2 > 0.0 else 1.0)
    ratio = ratio if fs2 > max_fs2 else 1.0
    return fx * ratio, fy * ratio, fz * ratio


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def contact_force(fsx, fsy, fsz, nx, ny, nz, un, vx, vy, vz, kn, ks, tan_phi, dt):
    """Steps 1, 3, 4 and 5 of the law, from the rotated shear force Fs, the normal n, the overlap
    un and the relative velocity v at the contact: returns (new Fs, F = −Fn − Fs on body 1)."""
    vx, vy, vz = tangential(vx, vy, vz, nx, ny, nz)
    fn = kn * un
    fnx, fny, fnz = fn * nx, fn * ny, fn * nz
    fsx = fsx - ks * (vx * dt)
    fsy = fsy - ks * (vy * dt)
    fsz = fsz - ks * (vz * dt)
    fsx, fsy, fsz = coulomb_cap(fsx, fsy, fsz, fnx, fny, fnz, tan_phi)
    return fsx, fsy, fsz, -fnx - fsx, -fny - fsy, -fnz - fsz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def cap_norm(mx, my, mz, limit):
    """Scale a vector back onto |M| ≤ limit (limit >= 0), as Yade caps the rolling moment: ×limit/|M|.
    (The square root only where the cap acts.)"""
    size2 = mx * mx + my * my + mz * mz
    if size2 > limit * limit:
        ratio = limit / math.sqrt(size2)
        return mx * ratio, my * ratio, mz * ratio
    return mx, my, mz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def rolling_moment(mx, my, mz, nx, ny, nz, wx, wy, wz, kr, limit, dt):
    """Mr ← Mr − kr·(w − (n·w)·n)·dt, capped at |Mr| ≤ limit: the rolling moment of a contact
    after one step, from its rotated value, the normal n and the relative angular velocity w."""
    wn = nx * wx + ny * wy + nz * wz
    mx = mx - kr * ((wx - wn * nx) * dt)
    my = my - kr * ((wy - wn * ny) * dt)
    mz = mz - kr * ((wz - wn * nz) * dt)
    return cap_norm(mx, my, mz, limit)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def twisting_moment(mx, my, mz, nx, ny, nz, wx, wy, wz, kt, limit, dt):
    """Mt ← Mt − kt·((n·w)·n)·dt, capped at |Mt| ≤ limit: the twisting moment after one step."""
    wn = nx * wx + ny * wy + nz * wz
    mx = mx - kt * ((wn * nx) * dt)
    my = my - kt * ((wn * ny) * dt)
    mz = mz - kt * ((wn * nz) * dt)
    return cap_norm(mx, my, mz, limit)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def damp(accel, vel, dt, damping):
    """Cundall's non-viscous damping of one component: a·(1 − λ·sign(a·(v + a·dt/2))).

    Branch-free: the sign is random from body to body, so a branch would be mispredicted half the
    time, and that costs more than the arithmetic.
    """
    p = accel * (vel + 0.5 * dt * accel)
    sign = (1.0 if p > 0.0 else 0.0) - (1.0 if p < 0.0 else 0.0)
    return accel * (1 - damping * sign)


@njit(cache=True)
def refresh_contact_constants(law, young, poisson, radius, material, first, neighbor, active, stiffness):
    """Set the constants of every active pair k (spheres first[k], neighbor[k]) anew from the
    material arrays, as if each contact formed now: after a change of the grains' elastic
    constants (the stored shear forces are kept)."""
    for k in range(active.shape[0]):
        if active[k]:
            i, j = first[k], neighbor[k]
            mi, mj = material[i], material[j]
            c1, c2 = contact_constants(law, young[mi], radius[i], poisson[mi], young[mj], radius[j], poisson[mj])
            stiffness[k, 0] = c1
            stiffness[k, 1] = c2
