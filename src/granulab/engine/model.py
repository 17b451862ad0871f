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

from ..errors import SpecError
from .kernels import bundles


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


def pair_stiffness(young1: float, radius1: float, poisson1: float,
                   young2: float, radius2: float, poisson2: float) -> tuple[float, float]:
    """(kn, ks) of a contact by the FrictPhys rule [N/m] (scalars or arrays); twin of the kernel's."""
    kna, knb = young1 * radius1, young2 * radius2
    ksa, ksb = kna * poisson1, knb * poisson2
    den = ksa + ksb
    ks = 2 * ksa * ksb / np.where(den > 0, den, 1.0) if np.ndim(den) else (2 * ksa * ksb / den if den > 0 else 0.0)
    return 2 * kna * knb / (kna + knb), ks
