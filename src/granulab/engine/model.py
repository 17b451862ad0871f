"""Static description of a DEM model: materials and the contact-parameter rules of a pair.

The rules are Yade's FrictMat/FrictPhys ones (``Ip2_FrictMat_FrictMat_FrictPhys``):

* normal stiffness  kn = 2·(E1·r1)·(E2·r2) / (E1·r1 + E2·r2)                [N/m]
* shear stiffness   ks = 2·(E1·r1·ν1)·(E2·r2·ν2) / (E1·r1·ν1 + E2·r2·ν2)     [N/m]
* friction          tan φc = tan(min(φ1, φ2))

where E is the material's "young" parameter [Pa], r the element radius [m] (both radii are the
sphere's radius against a wall) and ν the "poisson" parameter, which in Yade is the ratio ks/kn,
not Poisson's ratio. Equal spheres of one material give kn = E·r.
"""

from __future__ import annotations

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


# The material indices of a sample the lab prepares: the grains' material first, the walls' second
# (a test may add more, e.g. separate lateral walls and platens).
GRAIN_MATERIAL, WALL_MATERIAL = 0, 1


class MaterialTable:
    """The materials of a simulation as flat arrays for the kernels.

    ``young[m]``, ``poisson[m]`` per material and ``tan_friction[a, b] = tan(min(φa, φb))`` per pair.
    """

    def __init__(self, materials: list[Material]):
        if not materials:
            raise SpecError("materials", materials, "at least one material is needed")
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
        return bundles.Materials(self.young, self.poisson, self.tan_friction)

    def set_friction(self, index: int, friction_deg: float) -> None:
        """Change one material's friction angle; every contact uses the new value from the next step."""
        old = self.materials[index]
        self.materials[index] = Material(old.young, old.poisson, friction_deg, old.density, old.name)
        for b, other in enumerate(self.materials):
            t = math.tan(min(self.materials[index].friction_rad, other.friction_rad))
            self.tan_friction[index, b] = t
            self.tan_friction[b, index] = t


def pair_stiffness(young1, radius1, poisson1, young2, radius2, poisson2):
    """(kn, ks) of a contact [N/m] by the FrictPhys rule, the contact law's own (kernels.laws):

        kn = 2·E1·r1·E2·r2 / (E1·r1 + E2·r2),   ks = 2·ks1·ks2 / (ks1 + ks2),  ksi = νi·Ei·ri

    (ks = 0 where both ν are 0). Scalars give floats; arrays are broadcast against each other."""
    args = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64)
                                 for a in (young1, radius1, poisson1, young2, radius2, poisson2)))
    if args[0].ndim == 0:
        kn, ks = laws.pair_stiffness(*(float(a) for a in args))
        return float(kn), float(ks)
    shape = args[0].shape
    kn, ks = _pair_stiffness_each(*(np.ascontiguousarray(a).reshape(-1) for a in args))
    return kn.reshape(shape), ks.reshape(shape)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _pair_stiffness_each(young1, radius1, poisson1, young2, radius2, poisson2):
    """pair_stiffness of each element of six equal-length arrays."""
    n = young1.shape[0]
    kn, ks = np.empty(n), np.empty(n)
    for i in range(n):
        kn[i], ks[i] = laws.pair_stiffness(young1[i], radius1[i], poisson1[i], young2[i], radius2[i], poisson2[i])
    return kn, ks
