"""Static description of a DEM model: materials, the contact law and the contact-parameter rules of a pair.

Two normal laws (``MaterialTable.contact``):

"linear" (the default): Yade's FrictMat/FrictPhys rules (``Ip2_FrictMat_FrictMat_FrictPhys``):

* normal stiffness  kn = 2·(E1·r1)·(E2·r2) / (E1·r1 + E2·r2)                [N/m]
* shear stiffness   ks = 2·(E1·r1·ν1)·(E2·r2·ν2) / (E1·r1·ν1 + E2·r2·ν2)     [N/m]
* friction          tan φc = tan(min(φ1, φ2))

where E is the material's "young" parameter [Pa], r the element radius [m] (both radii are the
sphere's radius against a wall) and ν the "poisson" parameter, which in Yade is the ratio ks/kn,
not Poisson's ratio. Equal spheres of one material give kn = E·r.

"hertz_mindlin": Yade's MindlinPhys rules (``Ip2_FrictMat_FrictMat_MindlinPhys``), where E is
Young's modulus [Pa] and ν Poisson's ratio [-] of the grain material (kernels.laws.hertz_constants):

* normal force      Fn = kno·un^(3/2),  kno = 4/3·E*·√R*,  E* = E1·E2/((1 − ν1²)·E2 + (1 − ν2²)·E1)
* shear stiffness   ks = kso·√un,  kso = 2·√(4·R*)·G/(2 − ν),  G and ν the means of the two materials'
* R* = r1·r2/(r1 + r2) (against a wall, both radii are the sphere's: R* = r/2, as Yade has it)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..errors import SpecError
from .kernels import FASTMATH, bundles, laws


@dataclass(frozen=True)
class Material:
    """A FrictMat-like material.

    young: contact modulus E [Pa] (> 0); poisson: stiffness ratio ks/kn [-] (>= 0);
    friction_deg: interparticle friction angle [degree] in [0, 90); density: ρ [kg/m³] (> 0, or 0
    for a material used only by walls).
    """

    young: float
    poisson: float
    friction_deg: float
    density: float
    name: str = "material"

    def __post_init__(self):
        where = f"material '{self.name}'"
        if not (math.isfinite(self.young) and self.young > 0):
            raise SpecError("young", self.young, "a Young parameter must be a finite number > 0 Pa", where)
        if not (math.isfinite(self.poisson) and self.poisson >= 0):
            raise SpecError("poisson", self.poisson, "the stiffness ratio ks/kn must be finite and >= 0", where)
        if not (math.isfinite(self.friction_deg) and 0 <= self.friction_deg < 90):
            raise SpecError("friction_deg", self.friction_deg, "a friction angle must lie in [0, 90) degrees", where)
        if not (math.isfinite(self.density) and self.density >= 0):
            raise SpecError("density", self.density, "a density must be finite and >= 0 kg/m³ (> 0 for particles)", where)

    @property
    def friction_rad(self) -> float:
        return math.radians(self.friction_deg)


CONTACT_LAWS = {"linear": laws.LINEAR, "hertz_mindlin": laws.HERTZ_MINDLIN}


@dataclass(frozen=True)
class RollingResistance:
    """Rolling (and twisting) resistance of the sphere–sphere contacts, under either normal law:
    Yade's CohFrictPhys moment law without cohesion (kernels.laws.rolling_moment, twisting_moment),

        rolling moment    Mr ← Mr − kr·Δθr,  kr = αr·ks·r1·r2,  |Mr| ≤ ηr·min(r1, r2)·|Fn|
        twisting moment   Mt ← Mt − kt·Δθt,  kt = αt·ks·r1·r2,  |Mt| ≤ ηt·min(r1, r2)·|Fn|

    with Δθr, Δθt the relative rotation of the step about axes in the contact plane and along the
    normal [rad], ks the contact's shear stiffness [N/m]. rolling_stiffness αr, rolling_friction ηr,
    twisting_stiffness αt, twisting_friction ηt are dimensionless (>= 0); ηr = 0 and ηt = 0 (the
    default) is no resistance. Contacts with walls and the membrane have none (as in Yade, where
    a FrictMat wall gives a CohFrictMat sphere a FrictPhys contact)."""

    rolling_stiffness: float = 2.0
    rolling_friction: float = 0.0
    twisting_stiffness: float = 2.0
    twisting_friction: float = 0.0

    def __post_init__(self):
        for key, value in dataclasses.asdict(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise SpecError(key, value, "a finite coefficient >= 0")

    def __iter__(self):
        """(αr, ηr, αt, ηt), the order of bundles.Materials.rolling."""
        return iter(dataclasses.astuple(self))

    @property
    def active(self) -> bool:
        return self.rolling_friction > 0 or self.twisting_friction > 0


def check_contact_law(contact: str, materials: list[Material]) -> None:
    """A SpecError unless ``contact`` names a law and every material's poisson suits it (Hertz–Mindlin
    takes Poisson's ratio, in [0, 0.5))."""
    if contact not in CONTACT_LAWS:
        raise SpecError("contact", contact, "'linear' or 'hertz_mindlin'")
    if contact == "hertz_mindlin":
        for m in materials:
            if not m.poisson < 0.5:
                raise SpecError("poisson", m.poisson, "Poisson's ratio in [0, 0.5) under the hertz_mindlin law",
                                f"material '{m.name}'")


# The material indices of a sample the lab prepares: the grains' material first, the walls' second
# (a test may add more, e.g. separate lateral walls and platens).
GRAIN_MATERIAL, WALL_MATERIAL = 0, 1


class MaterialTable:
    """The materials of a simulation as flat arrays for the kernels.

    ``young[m]``, ``poisson[m]`` per material and ``tan_friction[a, b] = tan(min(φa, φb))`` per pair;
    ``contact``: the normal law of every contact, "linear" or "hertz_mindlin" (see the module);
    ``rolling``: the rolling resistance of the sphere pairs (RollingResistance; none by default).
    A new ``rolling`` holds from the next step on: the moments of existing contacts are kept, and
    capped by the new limit at their next step.
    """

    def __init__(self, materials: list[Material], contact: str = "linear", rolling: RollingResistance | None = None):
        if not materials:
            raise SpecError("materials", materials, "at least one material is needed")
        check_contact_law(contact, materials)
        self.contact = contact
        self.rolling = rolling if rolling is not None else RollingResistance()
        self.law = CONTACT_LAWS[contact]
        self.materials = list(materials)
        self.young = np.array([m.young for m in materials], dtype=np.float64)
        self.poisson = np.array([m.poisson for m in materials], dtype=np.float64)
        n = len(materials)
        self.tan_friction = np.empty((n, n), dtype=np.float64)
        for a in range(n):
            for b in range(n):
                self.tan_friction[a, b] = math.tan(min(materials[a].friction_rad, materials[b].friction_rad))

    def __len__(self) -> int:
        return len(self.materials)

    def kernel_arrays(self) -> bundles.Materials:
        return bundles.Materials(self.young, self.poisson, self.tan_friction, self.law,
                                 np.array(list(self.rolling), dtype=np.float64))

    def with_materials(self, materials: list[Material]) -> "MaterialTable":
        """A table of other materials under the same contact law and rolling resistance."""
        return MaterialTable(materials, self.contact, self.rolling)

    def normal_stiffness(self, m1, r1, m2, r2, overlap):
        """Tangent normal stiffness dFn/dun [N/m] of contacts of materials m1, m2 and radii r1, r2 [m]
        at ``overlap`` [m] (arrays broadcast): the linear law's kn, or Hertz's 3/2·kno·√un."""
        y, p = self.young, self.poisson
        if self.contact == "linear":
            return pair_stiffness(y[m1], r1, p[m1], y[m2], r2, p[m2])[0]
        kno, _ = hertz_constants(y[m1], r1, p[m1], y[m2], r2, p[m2])
        return 1.5 * kno * np.sqrt(np.maximum(overlap, 0.0))

    def critical_time_step(self, radius, mass, material) -> float:
        """The critical time step of spheres of these radii [m], masses [kg] and materials [s]: the
        P-wave step under the linear law, the Rayleigh step under Hertz–Mindlin (ρ from the mass,
        so that density scaling counts)."""
        return critical_step(self.contact, radius, density_of(radius, mass), self.young[material],
                             self.poisson[material])

    def set_friction(self, index: int, friction_deg: float) -> None:
        """Change one material's friction angle; every contact uses the new value from the next step."""
        old = self.materials[index]
        self.materials[index] = Material(old.young, old.poisson, friction_deg, old.density, old.name)
        for b, other in enumerate(self.materials):
            t = math.tan(min(self.materials[index].friction_rad, other.friction_rad))
            self.tan_friction[index, b] = t
            self.tan_friction[b, index] = t


def critical_step(contact: str, radius, density, young, poisson) -> float:
    """The critical time step [s] of spheres of these radii [m], densities [kg/m³] and elastic
    constants under ``contact`` (arrays broadcast; the smallest):

        linear         the P-wave step   min r·√(ρ/E)                              (Yade's PWaveTimeStep)
        hertz_mindlin  the Rayleigh step  min π·r·√(ρ/G)/(0.1631·ν + 0.8766),  G = E/(2·(1 + ν))

    The P-wave step is a wave's time across a grain radius, the Rayleigh step a surface wave's
    across a grain (the usual critical step of Hertz–Mindlin DEM)."""
    if contact == "linear":
        return float(np.min(radius / np.sqrt(young / density)))
    shear = young / (2 * (1 + poisson))
    return float(np.min(math.pi * radius * np.sqrt(density / shear) / (0.1631 * poisson + 0.8766)))


def density_of(radius, mass):
    """ρ [kg/m³] of spheres of these radii [m] and masses [kg]."""
    return mass / ((4.0 / 3) * math.pi * radius ** 3)


def pair_stiffness(young1, radius1, poisson1, young2, radius2, poisson2):
    """(kn, ks) of a contact [N/m] by the FrictPhys rule, the contact law's own (kernels.laws):

        kn = 2·E1·r1·E2·r2 / (E1·r1 + E2·r2),   ks = 2·ks1·ks2 / (ks1 + ks2),  ksi = νi·Ei·ri

    (ks = 0 where both ν are 0). Scalars give floats; arrays are broadcast against each other."""
    return _contact_constants(laws.LINEAR, young1, radius1, poisson1, young2, radius2, poisson2)


def hertz_constants(young1, radius1, poisson1, young2, radius2, poisson2):
    """(kno, kso) [N/m^1.5] of Hertz–Mindlin contacts (kernels.laws.hertz_constants). Scalars give
    floats; arrays are broadcast against each other."""
    return _contact_constants(laws.HERTZ_MINDLIN, young1, radius1, poisson1, young2, radius2, poisson2)


def _contact_constants(law, *values):
    """laws.contact_constants of ``law`` for scalars or broadcast arrays of (E1, r1, ν1, E2, r2, ν2)."""
    args = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in values))
    c1, c2 = _contact_constants_each(law, *(np.ascontiguousarray(a).reshape(-1) for a in args))
    if args[0].ndim == 0:
        return float(c1[0]), float(c2[0])
    return c1.reshape(args[0].shape), c2.reshape(args[0].shape)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _contact_constants_each(law, young1, radius1, poisson1, young2, radius2, poisson2):
    """laws.contact_constants of each element of six equal-length arrays."""
    n = young1.shape[0]
    c1, c2 = np.empty(n), np.empty(n)
    for i in range(n):
        c1[i], c2[i] = laws.contact_constants(law, young1[i], radius1[i], poisson1[i], young2[i], radius2[i],
                                              poisson2[i])
    return c1, c2
