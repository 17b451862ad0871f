"""Plots of a compression test (matplotlib, written as PNG without a display)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_history(history: dict[str, np.ndarray], summary: dict, folder: Path, title: str = "") -> list[Path]:
    """Write the four standard plots into ``folder``; returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    e1 = 100 * history["axial_strain"]
    out = []

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(e1, history["q"] / 1e3, color="C0")
    ax.set_xlabel("axial strain ε1 [%]")
    ax.set_ylabel("deviatoric stress q [kPa]", color="C0")
    ax2 = ax.twinx()
    ax2.plot(e1, history["friction_mobilized"], color="C1")
    ax2.set_ylabel("mobilized friction φmob [°]", color="C1")
    peak = summary.get("peak_friction_deg")
    if peak is not None and np.isfinite(peak):
        ax2.axhline(peak, color="C1", lw=0.6, ls="--")
        ax.set_title(f"{title}  φp = {peak:.1f}°".strip())
    out.append(_save(fig, folder / "q_friction_vs_axial_strain.png"))

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(e1, 100 * history["volumetric_strain"])
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("axial strain ε1 [%]")
    ax.set_ylabel("volumetric strain εv [%] (compression +)")
    psi = summary.get("dilatancy_deg")
    if psi is not None and np.isfinite(psi):
        ax.set_title(f"{title}  ψmax = {psi:.1f}°".strip())
    out.append(_save(fig, folder / "volumetric_vs_axial_strain.png"))

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(history["p"] / 1e3, history["q"] / 1e3)
    ax.set_xlabel("mean stress p [kPa]")
    ax.set_ylabel("deviatoric stress q [kPa]")
    ax.set_title(f"{title}  stress path".strip())
    out.append(_save(fig, folder / "stress_path.png"))

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(e1, history["stress_top"] / 1e3, label="top platen")
    ax.plot(e1, history["stress_bottom"] / 1e3, label="bottom platen")
    ax.plot(e1, history["platen_difference"] / 1e3, label="top − bottom")
    ax.set_xlabel("axial strain ε1 [%]")
    ax.set_ylabel("platen stress [kPa]")
    ax.legend()
    out.append(_save(fig, folder / "platen_stresses.png"))
    return out


def overlay_curves(curves: list[tuple[str, dict[str, np.ndarray]]], path: Path, title: str = "") -> Path:
    """q and εv against ε1 of several histories in one figure (e.g. granulab against Yade)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, h in curves:
        a.plot(100 * h["axial_strain"], h["q"] / 1e3, label=label)
        b.plot(100 * h["axial_strain"], 100 * h["volumetric_strain"], label=label)
    a.set_xlabel("axial strain ε1 [%]")
    a.set_ylabel("q [kPa]")
    b.set_xlabel("axial strain ε1 [%]")
    b.set_ylabel("volumetric strain εv [%] (compression +)")
    a.legend()
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_grading(report: dict, path: Path) -> Path:
    """The target grading curve and the prepared sample's, percent passing by mass on a log size
    axis (lab.preparation.grading_report), with d10, d50, d60, Cu and Cc of each."""
    sieves = 1e3 * np.asarray(report["sieves"])
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for key, style, label in (("target", "-", "target"), ("sample", "o", "sample")):
        c = report[key]
        text = f"{label}: d50 = {1e3 * c['d50']:.3g} mm, Cu = {c['cu']:.2f}, Cc = {c['cc']:.2f}"
        ax.semilogx(sieves, 100 * np.asarray(report[f"{key}_passing"]), style, ms=4, label=text)
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.set_xlabel("particle size d [mm]")
    ax.set_ylabel("percent passing by mass [%]")
    ax.set_ylim(0, 100)
    ax.grid(True, which="both", alpha=0.3)
    cut = report.get("cut_mass_fraction", 0.0)
    title = "grading" + (f" ({100 * cut:.1f} % of the mass cut as fines)" if cut else "")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, Path(path))
