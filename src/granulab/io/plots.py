"""Plots of a compression test (matplotlib, written as PNG without a display).

plot_history writes the standard plots of a results folder into plots/ (listed in its
docstring), each titled with the test's name in words (TEST_TITLES) and what it shows; the title
is also the PNG file's Title text. Stresses are drawn in kPa, strains in %.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

TEST_TITLES = {"triaxial": "Triaxial compression", "plane_strain": "Plane-strain compression",
               "true_triaxial": "True triaxial compression"}
STAGED_TITLES = {"triaxial": "Multi-stage triaxial test", "plane_strain": "Multi-stage plane-strain test",
                 "true_triaxial": "Multi-stage true triaxial test"}


def type_in_words(test_type: str | None) -> str:
    """The name of a test type in words ("plane_strain" → "Plane-strain compression"); an
    unknown type with its underscores as spaces, capitalized; '' for none."""
    if not test_type:
        return ""
    return TEST_TITLES.get(test_type, str(test_type).replace("_", " ").capitalize())


def _save(fig, path: Path, title: str = "") -> Path:
    """Write the figure as PNG (its title also in the file's Title text) and close it."""
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Title": title} if title else None)
    plt.close(fig)
    return path


def _titled(ax, title: str, detail: str = "") -> str:
    """Set the axes' title: the test's name, then ``detail`` after a colon; returns it."""
    text = f"{title}: {detail}" if title and detail else title or detail
    ax.set_title(text, fontsize=10)
    return text


def principal_stresses(history: dict[str, np.ndarray], test_type: str | None) -> list[tuple[str, np.ndarray]]:
    """(label, stress [Pa]) of the curves of the principal stresses: σ1 (stress_axial, the mean
    of the platens), σ2 (stress_y, the y walls) in a plane-strain or a true triaxial test, and σ3
    (sigma3: the x walls; in a triaxial test the mean of x and y, σ2 = σ3)."""
    curves = [("σ1 (platens)", history["stress_axial"])]
    if test_type in ("plane_strain", "true_triaxial") and "stress_y" in history:
        curves.append(("σ2 (y walls)", history["stress_y"]))
    curves.append(("σ3 (x walls)" if test_type != "triaxial" else "σ3 = σ2 (x and y walls)", history["sigma3"]))
    return curves


def s_t(history: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The MIT stress path: s = (σ1 + σ3)/2 and t = (σ1 − σ3)/2 [Pa]."""
    s1, s3 = np.asarray(history["stress_axial"]), np.asarray(history["sigma3"])
    return 0.5 * (s1 + s3), 0.5 * (s1 - s3)


def plot_history(history: dict[str, np.ndarray], summary: dict, folder: Path, title: str | None = None) -> list[Path]:
    """Write the standard plots into ``folder``; returns their paths. ``title``: the name the
    titles begin with (default, and for a test type such as "plane_strain": the test's name in
    words, type_in_words of summary["test_type"]). Stresses in kPa, strains in %:

        q_friction_vs_axial_strain.png     q [kPa] and φmob [°] against ε1 [%]
        volumetric_vs_axial_strain.png     εv [%] against ε1 [%]
        principal_stresses_vs_axial_strain.png  σ1, σ2 (plane strain, true triaxial), σ3 [kPa] against ε1 [%]
        stress_path.png                    q against p [kPa]
        stress_path_s_t.png                t = (σ1 − σ3)/2 against s = (σ1 + σ3)/2 [kPa]
        void_ratio_vs_log_p.png            e [-] against p [kPa] on a log axis
        platen_stresses.png                top, bottom and their difference [kPa] against ε1 [%]

    and for a multi-stage test the plots of plot_stages.
    """
    folder.mkdir(parents=True, exist_ok=True)
    test_type = summary.get("test_type")
    if not title or title in TEST_TITLES or title == test_type:
        title = type_in_words(title if title in TEST_TITLES else test_type)
        if summary.get("stages"):
            title = STAGED_TITLES.get(test_type, title)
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
    detail = "q and φmob"
    if peak is not None and np.isfinite(peak):
        ax2.axhline(peak, color="C1", lw=0.6, ls="--")
        # q still rising at the end: the last value is a lower bound, not a peak
        detail += f", φp = {peak:.1f}°" if summary.get("peak_reached", True) else f", φp ≥ {peak:.1f}° (not reached)"
    out.append(_save(fig, folder / "q_friction_vs_axial_strain.png", _titled(ax, title, detail)))

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(e1, 100 * history["volumetric_strain"])
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("axial strain ε1 [%]")
    ax.set_ylabel("volumetric strain εv [%] (compression +)")
    psi = summary.get("dilatancy_deg")
    detail = "volumetric strain" + (f", ψmax = {psi:.1f}°" if psi is not None and np.isfinite(psi) else "")
    out.append(_save(fig, folder / "volumetric_vs_axial_strain.png", _titled(ax, title, detail)))

    if all(k in history for k in ("stress_axial", "sigma3")):
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for (label, stress), style in zip(principal_stresses(history, test_type), ("-", "--", "-.")):
            ax.plot(e1, np.asarray(stress) / 1e3, style, label=label)
        ax.set_xlabel("axial strain ε1 [%]")
        ax.set_ylabel("principal stress [kPa]")
        ax.legend()
        out.append(_save(fig, folder / "principal_stresses_vs_axial_strain.png",
                         _titled(ax, title, "principal stresses")))

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(history["p"] / 1e3, history["q"] / 1e3)
    ax.set_xlabel("mean stress p = (σ1 + σ2 + σ3)/3 [kPa]")
    ax.set_ylabel("deviatoric stress q = σ1 − σ3 [kPa]")
    out.append(_save(fig, folder / "stress_path.png", _titled(ax, title, "stress path p–q")))

    if all(k in history for k in ("stress_axial", "sigma3")):
        out.append(plot_s_t(history, summary, folder / "stress_path_s_t.png", title))
    if all(k in history for k in ("void_ratio", "p")):
        out.append(plot_void_ratio_log_p(history, folder / "void_ratio_vs_log_p.png", title))

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(e1, history["stress_top"] / 1e3, label="top platen")
    ax.plot(e1, history["stress_bottom"] / 1e3, label="bottom platen")
    ax.plot(e1, history["platen_difference"] / 1e3, label="top − bottom")
    ax.set_xlabel("axial strain ε1 [%]")
    ax.set_ylabel("platen stress [kPa]")
    ax.legend()
    out.append(_save(fig, folder / "platen_stresses.png", _titled(ax, title, "platen stresses")))
    if summary.get("stages"):
        out += plot_stages(history, summary, folder, title)
    return out


def _stage_pieces(history: dict[str, np.ndarray], summary: dict):
    """(label, row indices) of each stage, each piece starting at the row before it (where the
    stage started), so that the pieces join up."""
    stage = np.asarray(history["stage"])
    names = {s["number"]: s.get("name") or f"{s['number']}: {s['type']}" for s in summary["stages"]}
    for number in np.unique(stage):
        rows = np.flatnonzero(stage == number)
        first = rows[0] - 1 if rows[0] > 0 else rows[0]
        yield names.get(int(number), f"{int(number)}"), np.arange(first, rows[-1] + 1)


def plot_stages(history: dict[str, np.ndarray], summary: dict, folder: Path, title: str = "") -> list[Path]:
    """The plots of a multi-stage test, each stage in its own colour (stresses in kPa, strains in %):

        stages_p_q.png              q against the mean effective stress p
        stages_void_ratio_log_p.png e against p on a log axis
        stages_q_vs_axial_strain.png  q against ε1 (the loops of a cyclic stage)
        stages_pore_pressure.png    u and ru = u/p0 against ε1 (only with an undrained stage)
    """
    title = title or STAGED_TITLES.get(summary.get("test_type"), type_in_words(summary.get("test_type")))
    pieces = list(_stage_pieces(history, summary))
    out = []
    for name, x, y, xlabel, ylabel, detail, logx in (
            ("stages_p_q.png", "p", "q", "mean effective stress p' [kPa]", "deviatoric stress q [kPa]",
             "stress path by stage", False),
            ("stages_void_ratio_log_p.png", "p", "void_ratio", "mean effective stress p' [kPa] (log scale)",
             "void ratio e [-]", "void ratio against log p by stage", True),
            ("stages_q_vs_axial_strain.png", "axial_strain", "q", "axial strain ε1 [%]", "deviatoric stress q [kPa]",
             "q against axial strain by stage", False)):
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for label, rows in pieces:
            xs = np.asarray(history[x])[rows] * (100 if x == "axial_strain" else 1e-3)
            ys = np.asarray(history[y])[rows] * (1e-3 if y == "q" else 1)
            (ax.semilogx if logx else ax.plot)(xs, ys, label=label)
        if logx:
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
        out.append(_save(fig, folder / name, _titled(ax, title, detail)))
    undrained = [s for s in summary["stages"] if s.get("drained") is False]
    if undrained and "pore_pressure" in history:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for label, rows in pieces:
            ax.plot(100 * np.asarray(history["axial_strain"])[rows], np.asarray(history["pore_pressure"])[rows] / 1e3,
                    label=label)
        ax.set_xlabel("axial strain ε1 [%]")
        ax.set_ylabel("pore pressure u = σ3,0 − σ3 [kPa]")
        ax.legend(fontsize=7)
        out.append(_save(fig, folder / "stages_pore_pressure.png", _titled(ax, title, "pore pressure by stage")))
    return out


def plot_s_t(history: dict[str, np.ndarray], summary: dict, path: Path, title: str = "") -> Path:
    """The s–t stress path (s = (σ1 + σ3)/2, t = (σ1 − σ3)/2, both in kPa, from s = 0), with
    the peak's line t = s·sin φp through the origin where the summary has the peak friction angle."""
    s, t = s_t(history)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(s / 1e3, t / 1e3, label="stress path")
    peak = summary.get("peak_friction_deg")
    if peak is not None and np.isfinite(peak) and np.any(np.isfinite(s)):
        top = float(np.nanmax(s)) / 1e3
        ax.plot([0, top], [0, top * np.sin(np.radians(peak))], "k--", lw=0.8,
                label=f"t = s·sin φp (φp {'=' if summary.get('peak_reached', True) else '≥'} {peak:.1f}°)")
        ax.legend()
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=min(0.0, float(np.nanmin(t)) / 1e3) if np.any(np.isfinite(t)) else 0.0)
    ax.set_xlabel("s = (σ1 + σ3)/2 [kPa]")
    ax.set_ylabel("t = (σ1 − σ3)/2 [kPa]")
    return _save(fig, Path(path), _titled(ax, title, "stress path s–t"))


def plot_void_ratio_log_p(history: dict[str, np.ndarray], path: Path, title: str = "") -> Path:
    """The void ratio e [-] against the mean stress p [kPa] on a log axis (the rows with p > 0),
    with the start and the end of the test marked."""
    p, e = np.asarray(history["p"]) / 1e3, np.asarray(history["void_ratio"])
    keep = (p > 0) & np.isfinite(e)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.semilogx(p[keep], e[keep])
    if keep.any():
        ax.plot(p[keep][0], e[keep][0], "o", color="C2", label="start")
        ax.plot(p[keep][-1], e[keep][-1], "s", color="C3", label="end")
        ax.legend()
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.set_xlabel("mean stress p [kPa] (log scale)")
    ax.set_ylabel("void ratio e [-]")
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, Path(path), _titled(ax, title, "void ratio against log p"))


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
    return _save(fig, path, title)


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
    title = "Grading" + (f" ({100 * cut:.1f} % of the mass cut as fines)" if cut else "")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, Path(path), title)


def plot_critical_state_line(states: list[dict], fit: dict, path: Path) -> Path:
    """The critical states of several tests in q–p' and e–ln p' with the fitted critical-state
    line (analysis.stages.fit_critical_state_line): q = M·p', e = Γ − λ·ln(p'/kPa)."""
    p = np.array([c["p"] for c in states]) / 1e3
    q = np.array([c["q"] for c in states]) / 1e3
    e = np.array([c["void_ratio"] for c in states])
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    a.plot(p, q, "o", label="end of each test")
    line = np.linspace(0, 1.1 * p.max(), 50)
    a.plot(line, fit["stress_ratio"] * line, "k--", lw=0.8,
           label=f"q = {fit['stress_ratio']:.3f}·p' (φcs = {fit['friction_deg']:.1f}°)")
    a.set_xlabel("mean effective stress p' [kPa]")
    a.set_ylabel("deviatoric stress q [kPa]")
    a.legend(fontsize=8)
    b.semilogx(p, e, "o")
    if "gamma" in fit:
        ps = np.geomspace(p.min() / 1.2, p.max() * 1.2, 50)
        b.semilogx(ps, fit["gamma"] - fit["lambda_"] * np.log(ps), "k--", lw=0.8,
                   label=f"e = {fit['gamma']:.3f} − {fit['lambda_']:.4f}·ln p'")
        b.legend(fontsize=8)
    b.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    b.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    b.set_xlabel("mean effective stress p' [kPa] (log scale)")
    b.set_ylabel("void ratio e [-]")
    title = "Critical-state line"
    fig.suptitle(title)
    return _save(fig, Path(path), title)
