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

__all__ = ["plot_run", "plot_compare"]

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
    fig.suptitle(title, fontsize=12)
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    tmp.replace(path)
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
