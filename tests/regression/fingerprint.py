"""Digests and fingerprints of a case's arrays, and the signature of the machine that made them.

A digest (SHA-256 of the bytes) is equal only for the same bits: it is compared where the
machine signature is the one it was recorded on (results are bit-identical per machine, not
across CPUs). A fingerprint (a few weighted sums) survives another CPU's round-off over a short
run and is compared everywhere, at a relative tolerance.
"""

from __future__ import annotations

import hashlib
import platform

import numpy as np


def machine_signature() -> str:
    """What decides the bits of a run here: the CPU numba compiles for and its features, the C
    library (sin, cos), and the numba and numpy versions."""
    import llvmlite.binding as llvm
    import numba
    from numba.core import config

    cpu = config.CPU_NAME or llvm.get_host_cpu_name()
    features = config.CPU_FEATURES if config.CPU_NAME else llvm.get_host_cpu_features().flatten()
    libc = "-".join(platform.libc_ver())
    text = f"{cpu}|{features}|{libc}|numba {numba.__version__}|numpy {np.__version__}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def digest(values: np.ndarray) -> str:
    a = np.ascontiguousarray(values, dtype=np.float64)
    return hashlib.sha256(str(a.shape).encode() + a.tobytes()).hexdigest()


def fingerprint(values: np.ndarray) -> list[float]:
    """[Σ|x|, Σ x·cos(k), Σ x·sin(2k)] over the flattened array (k = 0, 1, ...): mixes every entry,
    so that a change anywhere shows, with Σ|x| as the scale of the comparison."""
    x = np.asarray(values, dtype=np.float64).ravel()
    k = np.arange(x.size, dtype=np.float64)
    return [float(np.sum(np.abs(x))), float(np.sum(x * np.cos(k))), float(np.sum(x * np.sin(2 * k)))]
