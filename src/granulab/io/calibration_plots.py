"""The plots of a calibration (granulab.lab.calibration), written as PNG without a display:

    plots/overlay_<curve>.png   measured curve (points), the best simulation (red) and the other
                                good ones (grey: the spread of the sets within the credible
                                tolerance): q or q/p and εv against ε1
    plots/parameters.png        the parameters' pairwise scatter, coloured by misfit (log scale),
                                the best set starred and the true values (synthetic data) crossed;
                                on the diagonal each parameter's misfit (its profile), with the
                                credible range shaded

Stresses in kPa, strains in %.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.misfit import simulated_curve, stress_column  # noqa: E402

MAX_GREY = 30  # good simulations drawn at most, besides the best


def _save(fig, path: Path, title: str) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Title": title})
    plt.close(fig)
    return path


def _label(key: str) -> str:
    return key.split(".")[-1]


def plot_overlays(cal, best: dict, good: list[dict]) -> list[Path]:
    """One overlay per curve (module doc); ``cal`` is the Calibration."""
    from .results import read_history

    paths = []
    others = [t for t in sorted(good, key=lambda t: t["misfit"]) if t["number"] != best["number"]][:MAX_GREY]
    for i, name in enumerate(cal.names):
        meas = cal.measured[i]
        col = stress_column(meas)
        scale, unit = (1e-3, "q [kPa]") if col == "q" else (1.0, "stress ratio q/p [-]")
        has_v = "volumetric_strain" in meas
        fig, axes = plt.subplots(1, 2 if has_v else 1, figsize=(11 if has_v else 6, 4.2), squeeze=False)
        a = axes[0, 0]
        for k, t in enumerate(others + [best]):
            sim = simulated_curve(read_history(cal.sims / "runs" / t["runs"][i]))
            is_best = t is best
            style = dict(color="tab:red", lw=2.0, zorder=3) if is_best else dict(color="0.6", lw=0.8, alpha=0.7)
            label = ("best: " + ", ".join(f"{_label(key)} = {v:.4g}" for key, v in t["values"].items())) if is_best \
                else ("good sets" if k == 0 else None)
            a.plot(100 * sim["axial_strain"], scale * sim[col], label=label, **style)
            if has_v:
                axes[0, 1].plot(100 * sim["axial_strain"], 100 * sim["volumetric_strain"], **style)
        a.plot(100 * meas["axial_strain"], scale * meas[col], "o", color="k", ms=3.5, label="measured", zorder=4)
        a.set_xlabel("axial strain ε1 [%]")
        a.set_ylabel(unit)
        a.legend(fontsize=8)
        if has_v:
            b = axes[0, 1]
            b.plot(100 * meas["axial_strain"], 100 * meas["volumetric_strain"], "o", color="k", ms=3.5, zorder=4)
            b.set_xlabel("axial strain ε1 [%]")
            b.set_ylabel("volumetric strain εv [%] (compression +)")
        title = f"Calibration {cal.folder.name}, curve {name}: measured, best (misfit {best['misfit']:.3g}) and good sets"
        fig.suptitle(title, fontsize=10)
        safe = "".join(ch if ch.isalnum() or ch in "=_.-" else "_" for ch in name)
        paths.append(_save(fig, cal.folder / "plots" / f"overlay_{safe}.png", title))
    return paths


def plot_parameters(cal, evaluated: list[dict], best: dict, params: dict) -> Path:
    """The pairwise scatter of the parameters coloured by misfit, profiles on the diagonal."""
    keys = [p.key for p in cal.spec.parameters]
    scales = {p.key: p.scale for p in cal.spec.parameters}
    done = [t for t in evaluated if isinstance(t["misfit"], float) and math.isfinite(t["misfit"])]
    m = np.array([t["misfit"] for t in done])
    positive = m[m > 0]
    norm = matplotlib.colors.LogNorm(vmin=positive.min(), vmax=max(positive.max(), positive.min() * 1.01)) \
        if positive.size else None
    n = len(keys)
    fig, axes = plt.subplots(n, n, figsize=(3.6 * n + 1.2, 3.3 * n), squeeze=False)
    values = {k: np.array([t["values"][k] for t in done]) for k in keys}
    scatter = None
    for r, ky in enumerate(keys):
        for c, kx in enumerate(keys):
            ax = axes[r, c]
            if c > r:
                ax.axis("off")
                continue
            if scales[kx] == "log":
                ax.set_xscale("log")
            if r == c:  # the profile: misfit against the parameter
                ax.scatter(values[kx], np.maximum(m, positive.min() if positive.size else 1e-12), s=14,
                           c="tab:blue")
                ax.set_yscale("log")
                low, high = params[kx]["credible"]
                ax.axvspan(low, high, color="tab:green", alpha=0.15, label="credible range")
                ax.axvline(params[kx]["best"], color="tab:red", lw=1.2, label="best")
                if "true" in params[kx]:
                    ax.axvline(params[kx]["true"], color="k", ls="--", lw=1.0, label="true")
                ax.set_ylabel("misfit [-]")
                if r == 0:
                    ax.legend(fontsize=7)
            else:
                if scales[ky] == "log":
                    ax.set_yscale("log")
                scatter = ax.scatter(values[kx], values[ky], c=m, norm=norm, cmap="viridis_r", s=18)
                ax.plot(best["values"][kx], best["values"][ky], "*", color="tab:red", ms=14, mec="k", label="best")
                if "true" in params[kx] and "true" in params[ky]:
                    ax.plot(params[kx]["true"], params[ky]["true"], "x", color="k", ms=10, mew=2, label="true")
                ax.set_ylabel(ky)
                ax.legend(fontsize=7)
            ax.set_xlabel(kx)
    title = f"Calibration {cal.folder.name}: {len(done)} sets, coloured by misfit"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if scatter is not None:  # in the empty top-right corner
        bar = fig.colorbar(scatter, cax=axes[0, n - 1].inset_axes([0.1, 0.1, 0.06, 0.8]))
        bar.set_label("misfit [-]", fontsize=9)
    path = cal.folder / "plots" / "parameters.png"
    fig.savefig(path, dpi=120, metadata={"Title": title})
    plt.close(fig)
    return path
