"""Paper-style figures (matplotlib, headless Agg backend).

The layout is the paper's Fig. 2 / Fig. 3: (a) tracking of theta and phi
against their references, (b) tracking errors z11, z12, (c) u before
saturation, (d) the applied input sat(u) with the +-S_max bounds.  Angles are
drawn in degrees for reading at a glance; data files stay in SI units.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .fileio import PNG_MARK, atomic_write  # noqa: E402

__all__ = ["plot_run", "plot_compare", "save_figure", "plot_sweep_distribution", "plot_sweep_influence",
           "plot_signals", "plot_margins", "MARGIN_STYLES"]

_PITCH, _YAW = "tab:blue", "tab:red"


def _axes():
    fig, axs = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True, constrained_layout=True)
    titles = ["(a) Tracking performance", "(b) Tracking errors $z_{11}$, $z_{12}$",
              "(c) Control $u$ before saturation", "(d) Applied input sat($u$)"]
    ylabels = ["angle [deg]", "error [deg]", "$u$ [V]", "sat($u$) [V]"]
    for ax, title, ylabel in zip(axs.flat, titles, ylabels):
        ax.set_title(title, loc="left", fontsize=11)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    for ax in axs[1]:
        ax.set_xlabel("time [s]")
    return fig, axs


def _draw(axs, data: np.ndarray, label: str, style: str, s_max: Optional[float], alpha: float = 1.0):
    t = data["time"]
    deg = np.degrees
    suffix = f" ({label})" if label else ""
    a, b, c, d = axs.flat
    a.plot(t, deg(data["theta"]), style, color=_PITCH, lw=1.4, alpha=alpha, label=r"$\theta$" + suffix)
    a.plot(t, deg(data["phi"]), style, color=_YAW, lw=1.4, alpha=alpha, label=r"$\phi$" + suffix)
    if not label or style == "-":
        a.plot(t, deg(data["theta_ref"]), ":", color="k", lw=1.0, label=r"$\theta_d$, $\phi_d$")
        a.plot(t, deg(data["phi_ref"]), ":", color="k", lw=1.0)
    b.plot(t, deg(data["e_pitch"]), style, color=_PITCH, lw=1.2, alpha=alpha, label=r"$z_{11}$ pitch" + suffix)
    b.plot(t, deg(data["e_yaw"]), style, color=_YAW, lw=1.2, alpha=alpha, label=r"$z_{12}$ yaw" + suffix)
    c.plot(t, data["u_pitch"], style, color=_PITCH, lw=1.2, alpha=alpha, label=r"$u_1$ pitch" + suffix)
    c.plot(t, data["u_yaw"], style, color=_YAW, lw=1.2, alpha=alpha, label=r"$u_2$ yaw" + suffix)
    d.plot(t, data["Vp"], style, color=_PITCH, lw=1.2, alpha=alpha, label=r"$V_p$" + suffix)
    d.plot(t, data["Vy"], style, color=_YAW, lw=1.2, alpha=alpha, label=r"$V_y$" + suffix)
    if s_max is not None:
        for sign in (1, -1):
            d.axhline(sign * s_max, color="0.4", ls="--", lw=0.8)


def _finish(fig, axs, title: str, path: Path) -> Path:
    for ax in axs.flat:
        ax.legend(loc="best", fontsize=8, ncol=2, framealpha=0.85)
    fig.suptitle(title.replace("$", r"\$"), fontsize=12)  # a name is text, not mathtext
    return save_figure(fig, path, dpi=110)


def save_figure(fig, path, dpi: int = 100) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically and close it."""
    path = Path(path)
    try:
        with atomic_write(path, "wb") as fh:
            # The mark by which a later --out knows this figure as ours to replace (heli_cosim.fileio).
            fig.savefig(fh, dpi=dpi, format="png",
                        metadata={"Software": f"{PNG_MARK} (matplotlib {matplotlib.__version__})"})
    finally:
        plt.close(fig)
    return path


def plot_run(data: np.ndarray, path, title: str, s_max: Optional[float] = None) -> Path:
    """Draw one run in the Fig. 2 layout into the PNG ``path``."""
    fig, axs = _axes()
    _draw(axs, data, "", "-", s_max)
    return _finish(fig, axs, title, path)


def plot_compare(runs: Sequence[Tuple[str, np.ndarray]], path, title: str,
                 s_max: Optional[float] = None) -> Path:
    """Overlay runs (first solid, second dashed) in the Fig. 2 layout."""
    fig, axs = _axes()
    for i, (label, data) in enumerate(runs):
        _draw(axs, data, label, "-" if i == 0 else "--", s_max, alpha=1.0 if i == 0 else 0.85)
    return _finish(fig, axs, title, path)


def plot_sweep_distribution(errors, path) -> Path:
    """Histograms of the steady RMS error [deg] per axis and grid group:
    ``errors = {"pitch": {group: values}, "yaw": {...}}``."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for ax, axis in zip(axs, ("pitch", "yaw")):
        groups = errors[axis]
        all_vals = np.concatenate([np.asarray(v, float) for v in groups.values()])
        bins = np.logspace(np.log10(max(all_vals.min(), 1e-6)), np.log10(max(all_vals.max(), 1e-5)), 30)
        for label, vals in groups.items():
            if len(vals):
                ax.hist(vals, bins=bins, alpha=0.6, label=label)
        ax.set_xscale("log")
        ax.set_xlabel(f"{axis} steady RMS error [deg]")
        ax.set_ylabel("runs")
        ax.set_title(f"{axis}: distribution of the RMS error", loc="left")
        ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_sweep_influence(points, parameter: str, r: float, path) -> Path:
    """Pitch steady RMS error [deg] against one sampled parameter, per grid
    group: ``points = {group: (x values, errors)}``; ``r`` is the correlation shown."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    for label, (x, y) in points.items():
        ax.scatter(x, y, s=12, alpha=0.7, label=label)
    ax.set_yscale("log")
    ax.set_xlabel(parameter)
    ax.set_ylabel("pitch steady RMS error [deg]")
    ax.set_title(f"pitch error against {parameter} (r = {r:.2f})", loc="left")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_signals(data: np.ndarray, path, title: str, s_max: Optional[float] = None) -> Path:
    """The controller's internal signals of one run, on three panels: |u| before
    saturation (log scale) [V], the observer estimate Ξ̂ [rad/s²] and the NN term [rad/s²]."""
    t = data["time"]
    fig, axs = plt.subplots(3, 1, figsize=(11, 8), sharex=True, constrained_layout=True)
    axs[0].semilogy(t, np.abs(data["u_pitch"]) + 1e-12, label="|u| pitch")
    axs[0].semilogy(t, np.abs(data["u_yaw"]) + 1e-12, label="|u| yaw")
    if s_max is not None:
        axs[0].axhline(s_max, color="k", ls="--", lw=0.8, label=f"S_max = {s_max:g} V")
    axs[0].set_ylabel("|u| [V]")
    axs[0].set_title("(a) control before saturation", loc="left")
    axs[1].plot(t, data["xi_hat_pitch"], label=r"$\hat\Xi$ pitch")
    axs[1].plot(t, data["xi_hat_yaw"], label=r"$\hat\Xi$ yaw")
    axs[1].set_ylabel(r"$\hat\Xi$ [rad/s$^2$]")
    axs[1].set_title("(b) observer estimate of the lumped disturbance", loc="left")
    axs[2].plot(t, data["nn_pitch"], label="NN pitch")
    axs[2].plot(t, data["nn_yaw"], label="NN yaw")
    axs[2].set_ylabel(r"$F^{-1}\hat W^T H$ [rad/s$^2$]")
    axs[2].set_xlabel("time [s]")
    axs[2].set_title("(c) NN compensation term", loc="left")
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title.replace("$", r"\$"), fontsize=12)
    return save_figure(fig, path)


def plot_tune_history(trials, scores, path, title: str) -> Path:
    """Score per trial (log scale) and the best so far; ``None`` scores are failed trials."""
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    pts = [(t, s) for t, s in zip(trials, scores) if s is not None and s > 0]
    if pts:
        order = sorted(pts)
        ax.scatter([t for t, _ in order], [s for _, s in order], s=10, alpha=0.6, label="trial")
        best, run = [], float("inf")
        for _, s in order:
            run = min(run, s)
            best.append(run)
        ax.step([t for t, _ in order], best, where="post", color="k", lw=1.2, label="best so far")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no trial finished with a score", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("trial")
    ax.set_ylabel("score [deg]")
    ax.grid(True, alpha=0.3)
    ax.set_title(title, loc="left", fontsize=10)
    return save_figure(fig, path)


def plot_tune_importance(importances, path, title: str) -> Path:
    """Horizontal bars of the parameter importances."""
    names = list(importances)[::-1]
    fig, ax = plt.subplots(figsize=(7, 0.4 * len(names) + 1.5), constrained_layout=True)
    ax.barh(names, [importances[n] for n in names], color="tab:blue")
    ax.set_xlabel("importance")
    ax.set_title(title, loc="left", fontsize=10)
    return save_figure(fig, path)


def plot_nn_heatmap(rows, grid, path) -> Path:
    """Pitch error reduction by the NN [%] over Γw × σ1, one panel per setup and
    (nodes, width) pair; diverged designs are grey with an x."""
    gammas, sigmas = grid["controller.Gamma_w"], grid["controller.sigma_1"]
    setups = list(dict.fromkeys(r["setup"] for r in rows))
    shapes = list(dict.fromkeys((r["nn_nodes"], r["nn_width"]) for r in rows))
    fig, axs = plt.subplots(len(shapes), len(setups), figsize=(4.2 * len(setups), 3.4 * len(shapes)),
                            constrained_layout=True, squeeze=False)
    vmax = 100.0  # colours clipped at +-100 %: a 90-fold worsening would wash out the rest; numbers are exact
    image = None
    for i, shape in enumerate(shapes):
        for j, setup in enumerate(setups):
            ax = axs[i][j]
            z = np.full((len(sigmas), len(gammas)), np.nan)
            for r in rows:
                if r["setup"] == setup and (r["nn_nodes"], r["nn_width"]) == shape:
                    gi, si = gammas.index(r["Gamma_w"]), sigmas.index(r["sigma_1"])
                    if r["reduction_pitch"] is not None:
                        z[si, gi] = 100 * r["reduction_pitch"]
                    else:
                        ax.text(gi, si, "x", ha="center", va="center", color="0.3")
            image = ax.imshow(z, origin="lower", cmap="RdBu", vmin=-vmax, vmax=vmax, aspect="auto")
            for (si, gi), v in np.ndenumerate(z):
                if np.isfinite(v):
                    ax.text(gi, si, f"{v:.2g}", ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(gammas)), [f"{g:g}" for g in gammas], fontsize=7)
            ax.set_yticks(range(len(sigmas)), [f"{s:g}" for s in sigmas], fontsize=7)
            ax.set_xlabel("Γw")
            ax.set_ylabel("σ1")
            ax.set_title(f"{setup}: {shape[0]} nodes, width {shape[1]:g}", loc="left", fontsize=9)
    fig.colorbar(image, ax=axs, shrink=0.6, extend="min",
                 label="pitch error reduction by the NN [%] (colour clipped at -100 %; x: diverged)")
    fig.suptitle("The NN's effect on the steady pitch RMS error: 1 - (NN on) / (NN off)", fontsize=11)
    return save_figure(fig, path)


# Cell categories of plot_margins: (marker, colour, legend text).
MARGIN_STYLES = {
    "tracks": ("o", "tab:green", "tracks (RMS within the target)"),
    "loose": ("o", "yellowgreen", "verdict tracks, RMS above the target"),
    "saturates": ("s", "tab:orange", "saturates"),
    "chatters": ("D", "tab:red", "chatters"),
    "wound_up": ("v", "tab:purple", "wound up"),
    "ended": ("x", "k", "diverged or failed"),
}


def plot_margins(panels, path, title: str) -> Path:
    """A verdict map per grid line: one panel per ``(panel title, x label,
    x values, rows)``, ``rows`` a list of ``(design label, categories,
    margin)`` with one :data:`MARGIN_STYLES` category per x value and the
    design's margin (an x value, or None).  A bar runs from the first x value
    to the margin: the span over which the design tracks throughout."""
    n_rows = max((len(rows) for *_, rows in panels), default=1)
    fig, axs = plt.subplots(1, len(panels), figsize=(5.8 * len(panels), 0.55 * n_rows + 2.2),
                            constrained_layout=True, squeeze=False)
    seen = set()
    for ax, (panel_title, xlabel, xs, rows) in zip(axs[0], panels):
        for i, (label, categories, margin) in enumerate(rows):
            y = len(rows) - 1 - i
            if margin is not None and margin in xs:
                ax.barh(y, xs.index(margin) + 0.3, left=-0.15, height=0.5, color="tab:green", alpha=0.18)
            for j, category in enumerate(categories):
                marker, colour, text = MARGIN_STYLES.get(category, MARGIN_STYLES["ended"])
                ax.scatter(j, y, marker=marker, color=colour, s=70, zorder=3,
                           label=None if category in seen else text)
                seen.add(category)
        ax.set_yticks(range(len(rows)), [label for label, *_ in rows][::-1])
        ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
        ax.set_xlim(-0.5, len(xs) - 0.5)
        ax.set_ylim(-0.6, len(rows) - 0.4)
        ax.set_xlabel(xlabel)
        ax.set_title(panel_title, loc="left", fontsize=10)
        ax.grid(True, axis="x", alpha=0.3)
    fig.legend(*_legend(axs), loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle(title, fontsize=11)
    return save_figure(fig, path)


def _legend(axs):
    """One legend for every panel, in MARGIN_STYLES order."""
    handles = {}
    for ax in axs.flat:
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    order = [text for *_, text in MARGIN_STYLES.values() if text in handles]
    return [handles[t] for t in order], order
