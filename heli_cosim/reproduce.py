"""``heli-cosim reproduce``: the paper's claims, measured, in one report.

Runs, from the scenario files, the paper's two cases with the printed
parameters; a one-parameter-at-a-time scan for the smallest change of design
parameters under which case 1 reproduces every qualitative claim of Sec. 4;
an ablation (observer, NN, parameters, plant mismatch); a study of the NN's
contribution; and the LQR + integral baseline on the scenarios beyond the
paper.  Writes ``report.md`` (figures embedded), ``metrics.csv``,
``metrics.md`` and the PNGs into the output folder.  Every number and every
verdict in the report is computed here from the runs; nothing is pasted.
"""

from __future__ import annotations

import copy
import csv
import math
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from .fmu import FmuFile
from .master import Master, RunResult
from .metrics import compute_metrics
from .scenario import load_scenario, parse_scenario

__all__ = ["reproduce", "CLAIM_RMS_DEG", "CLAIM_RATIO"]

CLAIM_RMS_DEG = 0.01  # steady RMS error on both axes after 10 s [deg]
CLAIM_RATIO = 5.0  # case 1 at least this much better than case 2 on both axes
S_MAX = 24.0

# One parameter at a time: (label, controller keys it sets, candidate values).
SCAN = (
    ("gamma", ("gamma",), (0.05, 0.02, 0.01, 0.005)),
    ("F", ("F_pitch", "F_yaw"), (5.0, 2.0, 1.0, 30.0, 60.0)),
    ("k1", ("k1_pitch", "k1_yaw"), (5.0, 30.0)),
    ("k2", ("k2_pitch", "k2_yaw"), (10.0, 40.0)),
    ("Gamma_w", ("Gamma_w",), (1.5, 150.0)),
    ("sigma_1", ("sigma_1",), (0.01, 1.0)),
)
PRINTED = {"gamma": 0.1, "F": 15.0, "k1": 15.0, "k2": 20.0, "Gamma_w": 15.0, "sigma_1": 0.1}
MISMATCH = {"Ma": 1.075 * 1.2, "Kpp": 0.0011 * 0.8, "Dy": 0.022 * 1.5}
NN_STUDY = (("Gamma_w", (150.0, 1500.0)), ("nn_nodes", (8, 128)), ("nn_width", (1.0, 4.0)),
            ("nn_scale_angle", (0.1,)), ("sigma_1", (0.01,)))
BEYOND = ("paper_case1", "plant_mismatch", "step_setpoints", "sensor_realism", "gust")


@dataclass
class Row:
    label: str
    scenario: str
    controller: str
    changes: str
    result: RunResult
    metrics: Dict[str, Any]

    def rms_deg(self, axis: str) -> Optional[float]:
        v = self.metrics[axis]["rms_error"]
        return None if v is None else math.degrees(v)

    def max_deg(self, axis: str) -> Optional[float]:
        v = self.metrics[axis]["max_abs_error"]
        return None if v is None else math.degrees(v)

    @property
    def max_sat(self) -> float:
        d = self.result.data
        return float(max(np.abs(d["Vp"]).max(), np.abs(d["Vy"]).max())) if len(d) else 0.0

    def steady(self, axis: str) -> float:
        """Steady RMS error [deg]; a run that did not finish counts as infinite."""
        v = self.rms_deg(axis)
        return math.inf if (v is None or not self.result.complete) else v


class _Runner:
    def __init__(self, fmu_paths: Dict[str, Path], scenario_dir: Path, log: Callable[[str], None]):
        self.files = {name: FmuFile(fmu_paths[name], name) for name in ("HeliController", "HeliLQRI", "HeliPlant")}
        self.masters = {c: Master(self.files[c], self.files["HeliPlant"]) for c in ("HeliController", "HeliLQRI")}
        self.dir = scenario_dir
        self.log = log
        self.rows: List[Row] = []

    def close(self):
        for m in self.masters.values():
            m.close()
        for f in self.files.values():
            f.close()

    def run(self, label: str, scenario: str, controller: Dict[str, Any] = None, plant: Dict[str, Any] = None,
            lqri: bool = False) -> Row:
        path = self.dir / f"{scenario}.toml"
        data = copy.deepcopy(load_scenario(path).data)
        changes = []
        if lqri:
            data["controller_fmu"] = "HeliLQRI"
            s_max = data.get("controller", {}).get("S_max", S_MAX)
            data["controller"] = {"S_max": s_max}
        for k, v in (controller or {}).items():
            data.setdefault("controller", {})[k] = v
            changes.append(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}")
        for k, v in (plant or {}).items():
            data.setdefault("plant", {})[k] = v
            changes.append(f"plant {k} = {v:g}")
        sc = parse_scenario(data, str(path), path.parent, scenario)
        started = time.perf_counter()
        result = self.masters[sc.controller_fmu].run(sc)
        row = Row(label, scenario, sc.controller_fmu, ", ".join(changes) or "printed",
                  result, compute_metrics(result.data, sc.settle_time))
        self.rows.append(row)
        status = "" if result.complete else f" ({result.error})"
        self.log(f"  {label}: pitch {_fmt(row.rms_deg('pitch'))} deg, yaw {_fmt(row.rms_deg('yaw'))} deg RMS"
                 f"{status}  [{time.perf_counter() - started:.1f} s]")
        return row


def _fmt(v, digits=3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "∞"
    return f"{v:.{digits}g}"


def _claims(case1: Row, case2: Row) -> Dict[str, bool]:
    steady = all(case1.steady(a) <= CLAIM_RMS_DEG for a in ("pitch", "yaw"))
    bounded = case1.max_sat <= S_MAX + 1e-12 and case2.max_sat <= S_MAX + 1e-12
    better = all(case1.steady(a) * CLAIM_RATIO <= case2.steady(a) for a in ("pitch", "yaw"))
    return {"steady": steady, "bounded": bounded, "better": better, "complete": case1.result.complete}


def _figure_fig2(row: Row, path: Path, title: str) -> None:
    from .plots import plot_run
    plot_run(row.result.data, path, title, s_max=S_MAX)


def _figure_evidence(row: Row, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    d = row.result.data
    t = d["time"]
    fig, axs = plt.subplots(3, 1, figsize=(11, 8), sharex=True, constrained_layout=True)
    axs[0].semilogy(t, np.abs(d["u_pitch"]) + 1e-12, label="|u| pitch")
    axs[0].semilogy(t, np.abs(d["u_yaw"]) + 1e-12, label="|u| yaw")
    axs[0].axhline(S_MAX, color="k", ls="--", lw=0.8, label="S_max = 24 V")
    axs[0].set_ylabel("|u| [V]")
    axs[0].set_title("(a) control before saturation: it winds up far past S_max", loc="left")
    axs[1].plot(t, d["xi_hat_pitch"], label=r"$\hat\Xi$ pitch")
    axs[1].plot(t, d["xi_hat_yaw"], label=r"$\hat\Xi$ yaw")
    axs[1].set_ylabel(r"$\hat\Xi$ [rad/s$^2$]")
    axs[1].set_title("(b) observer estimate of the lumped disturbance", loc="left")
    axs[2].plot(t, d["nn_pitch"], label="NN pitch")
    axs[2].plot(t, d["nn_yaw"], label="NN yaw")
    axs[2].set_ylabel(r"$F^{-1}\hat W^T H$ [rad/s$^2$]")
    axs[2].set_xlabel("time [s]")
    axs[2].set_title("(c) NN compensation term", loc="left")
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"Why {row.label} fails: the signals", fontsize=12)
    tmp = path.with_name(path.name + ".part")
    fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    os.replace(tmp, path)


def _figure_compare(rows: List[Row], path: Path, title: str) -> None:
    from .plots import plot_compare
    plot_compare([(r.label.split(": ")[-1], r.result.data) for r in rows], path, title, s_max=S_MAX)


def _table(header: List[str], rows: List[List[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _metrics_cells(r: Row) -> List[str]:
    return [_fmt(r.rms_deg("pitch")), _fmt(r.rms_deg("yaw")), _fmt(r.max_deg("pitch")), _fmt(r.max_deg("yaw")),
            _fmt(r.metrics["pitch"]["rms_voltage"]), _fmt(r.metrics["yaw"]["rms_voltage"]),
            _fmt(100 * (r.metrics["pitch"]["saturated_fraction"] or 0), 3) + " / "
            + _fmt(100 * (r.metrics["yaw"]["saturated_fraction"] or 0), 3),
            "yes" if r.result.complete else r.result.error.split(":")[0]]


METRIC_HEADER = ["RMS e pitch [deg]", "RMS e yaw [deg]", "max e pitch [deg]", "max e yaw [deg]",
                 "RMS V pitch [V]", "RMS V yaw [V]", "saturated [%] p / y", "ran to 40 s"]


def _nn_evidence(row: Row) -> str:
    """What the NN term amounts to in a run, against the disturbance it helps compensate."""
    d = row.result.data
    steady = d["time"] >= 10.0
    rms = lambda x: float(np.sqrt(np.mean(x[steady] ** 2)))
    nn_p, nn_y = rms(d["nn_pitch"]), rms(d["nn_yaw"])
    dp, dy = rms(d["d_pitch"]), rms(d["d_yaw"])
    return (f"its term F⁻¹ŴᵀH has an RMS of {nn_p:.2g} rad/s² on pitch and {nn_y:.2g} rad/s² on yaw after "
            f"10 s, {100 * nn_p / dp:.2g} % and {100 * nn_y / dy:.2g} % of the RMS external disturbance alone "
            f"({dp:.2g} and {dy:.2g} rad/s²). The adaptive law (35) drives Ŵ with F⁻¹z2 (F = 15) against the "
            "σ-modification, and z2 is small once tracking settles, so Ŵ stays small.")


def _eigen_explanation(gamma: float) -> Tuple[float, float, float, float]:
    """Eigenvalues of P P^T at theta = 0 (Table 1) and the share
    lambda / (lambda + gamma) of the command that reaches the plant along each."""
    jp = 0.0215 + 1.075 * 0.002 ** 2
    jy = 0.0237 + 1.075 * 0.002 ** 2
    p = np.array([[0.0011 / jp, 0.0021 / jp], [-0.0027 / jy, 0.0022 / jy]])
    lam = np.sort(np.linalg.eigvalsh(p @ p.T))
    share = lam / (lam + gamma)
    return float(lam[0]), float(lam[1]), float(share[0]), float(share[1])


def reproduce(fmu_paths: Dict[str, Path], out_dir, scenario_dir: Path,
              log: Callable[[str], None] = print, docs_dir: Optional[Path] = None) -> Path:
    """Run everything and write the report; returns the path of report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    runner = _Runner(fmu_paths, Path(scenario_dir), log)
    figs: Dict[str, str] = {}
    try:
        log("paper cases, printed parameters")
        c1 = runner.run("case 1 (printed)", "paper_case1")
        c2 = runner.run("case 2 (printed)", "paper_case2")
        printed_claims = _claims(c1, c2)

        log("one parameter at a time")
        scan: List[Tuple[str, float, Row, Row, Dict[str, bool]]] = []
        for label, keys, values in SCAN:
            for value in values:
                changes = {k: value for k in keys}
                a = runner.run(f"case 1, {label} = {value:g}", "paper_case1", changes)
                b = runner.run(f"case 2, {label} = {value:g}", "paper_case2", changes)
                scan.append((label, value, a, b, _claims(a, b)))
        passing = [s for s in scan if all(s[4].values())]
        best = min(passing, key=lambda s: abs(math.log10(s[1] / PRINTED[s[0]]))) if passing else None
        changed = {k: best[1] for k in dict((l, ks) for l, ks, _ in SCAN)[best[0]]} if best else {}

        log("ablation")
        ablation = []
        for params_label, params in (("printed", {}), ("changed", changed)):
            if params_label == "changed" and not changed:
                continue
            for plant_label, plant in (("nominal", {}), ("mismatch", MISMATCH)):
                for obs in (True, False):
                    for nn in (True, False):
                        ctrl = {**params, "use_observer": obs, "use_nn": nn}
                        r = runner.run(f"{params_label}, {plant_label}, observer {'on' if obs else 'off'}, "
                                       f"NN {'on' if nn else 'off'}", "paper_case1", ctrl, plant)
                        ablation.append((params_label, plant_label, obs, nn, r))

        log("NN study")
        nn_rows = []
        base_ctrl = {**changed, "use_observer": False}
        for key, values in (("default", (None,)),) + NN_STUDY:
            for value in values:
                extra = {} if value is None else {key: value}
                on = runner.run(f"NN study {key}{'' if value is None else f' = {value:g}'} NN on",
                                "paper_case1", {**base_ctrl, **extra, "use_nn": True}, MISMATCH)
                off = runner.run(f"NN study {key}{'' if value is None else f' = {value:g}'} NN off",
                                 "paper_case1", {**base_ctrl, **extra, "use_nn": False}, MISMATCH)
                nn_rows.append((key, value, on, off))

        log("scenarios beyond the paper, three controllers")
        beyond = []
        for sc in BEYOND:
            beyond.append((sc, runner.run(f"{sc}: NN printed", sc),
                           runner.run(f"{sc}: NN changed", sc, changed) if changed else None,
                           runner.run(f"{sc}: LQR+I", sc, lqri=True)))

        # -- figures ----------------------------------------------------------------
        _figure_fig2(c1, out / "fig2_case1_printed.png", "Case 1 (observer on), printed parameters")
        _figure_fig2(c2, out / "fig3_case2_printed.png", "Case 2 (observer off), printed parameters")
        _figure_evidence(c1, out / "case1_printed_signals.png")
        figs.update(fig2="fig2_case1_printed.png", fig3="fig3_case2_printed.png", evidence="case1_printed_signals.png")
        if best:
            _figure_fig2(best[2], out / "fig2_case1_changed.png", f"Case 1, {best[0]} = {best[1]:g}")
            _figure_fig2(best[3], out / "fig3_case2_changed.png", f"Case 2, {best[0]} = {best[1]:g}")
            figs.update(fig2c="fig2_case1_changed.png", fig3c="fig3_case2_changed.png")
        for sc, printed_row, changed_row, lqri_row in beyond:
            rows = [r for r in (changed_row, lqri_row) if r is not None]
            _figure_compare(rows, out / f"beyond_{sc}.png",
                            f"{sc}: {' (solid) vs '.join(r.label.split(': ')[-1] for r in rows)} (dashed)")
            figs[f"beyond_{sc}"] = f"beyond_{sc}.png"
    finally:
        runner.close()

    # -- metrics files ------------------------------------------------------------------
    with open(out / "metrics.csv.part", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["label", "scenario", "controller", "changes", "complete", "error"]
                   + [f"{a}_{k}" for a in ("pitch", "yaw") for k in c1.metrics["pitch"]])
        for r in runner.rows:
            w.writerow([r.label, r.scenario, r.controller, r.changes, r.result.complete, r.result.error or ""]
                       + [r.metrics[a][k] for a in ("pitch", "yaw") for k in r.metrics[a]])
    os.replace(out / "metrics.csv.part", out / "metrics.csv")
    all_table = _table(["run", "scenario", "controller", "changes"] + METRIC_HEADER,
                       [[r.label, r.scenario, r.controller, r.changes] + _metrics_cells(r) for r in runner.rows])
    (out / "metrics.md.part").write_text("# All runs of the reproduction\n\n" + all_table + "\n")
    os.replace(out / "metrics.md.part", out / "metrics.md")

    # -- the report ---------------------------------------------------------------------
    lam1, lam2, share1, share2 = _eigen_explanation(0.1)
    _, _, share1c, share2c = _eigen_explanation(changed.get("gamma", 0.1))
    yes = lambda b: "**yes**" if b else "**no**"
    ev = c1.result.data
    umax = float(max(np.abs(ev["u_pitch"]).max(), np.abs(ev["u_yaw"]).max())) if len(ev) else float("nan")
    lines = [
        "# Reproduction report: adaptive NN control of a 2-DOF helicopter",
        "",
        "Regenerated by `heli-cosim reproduce` (the report folder `results/reproduction/` and this file). "
        f"{len(runner.rows)} closed-loop runs of 40 s at 1 kHz through the fmpy master, "
        f"{time.perf_counter() - started:.0f} s. Metrics after t = 10 s; the claims are checked as: "
        f"steady RMS tracking error ≤ {CLAIM_RMS_DEG}° on both axes, |sat(u)| ≤ 24 V throughout, and case 1 "
        f"at least {CLAIM_RATIO:g}× better than case 2 in steady RMS error on both axes.",
        "",
        "## 1. The paper's cases with the printed parameters",
        "",
        "Sec. 4: k1 = diag(15, 15), k2 = diag(20, 20), Γw = 15 I, σ1 = 0.1, γ = 0.1, F = diag(15, 15), "
        "S_max = 24 V; references x_d = [π/18 sin t, 5π/36 sin t], d(t) = [−0.2 sin t, −0.1 (sin 0.5t + sin 0.2t)].",
        "",
        _table(["run"] + METRIC_HEADER, [[r.label] + _metrics_cells(r) for r in (c1, c2)]),
        "",
        f"- Does the tracking error of case 1 converge to a small value? {yes(printed_claims['steady'])} "
        f"(steady RMS {_fmt(c1.steady('pitch'))}° / {_fmt(c1.steady('yaw'))}°).",
        f"- Is |sat(u)| ≤ 24 V? {yes(printed_claims['bounded'])} (max {_fmt(c1.max_sat)} V and {_fmt(c2.max_sat)} V).",
        f"- Is case 1 better than case 2? {yes(all(c1.steady(a) < c2.steady(a) for a in ('pitch', 'yaw')))}; "
        f"at least {CLAIM_RATIO:g}× better? {yes(printed_claims['better'])}.",
        "",
        f"![Fig. 2 layout, case 1 printed]({figs['fig2']})",
        "",
        f"![Fig. 3 layout, case 2 printed]({figs['fig3']})",
        "",
    ]
    if not all(printed_claims.values()):
        lines += [
            "**As printed, case 1 does not reproduce the paper's Fig. 2.** The evidence, in the controller's "
            f"own outputs: u before saturation grows to {_fmt(umax)} V, the observer estimate Ξ̂ grows with it, "
            "and the NN term stays negligible:",
            "",
            f"![signals of case 1]({figs['evidence']})",
            "",
            f"Why: the eigenvalues of P Pᵀ at θ = 0 are {lam1:.4f} and {lam2:.4f}, small against γ = 0.1, so "
            f"(P Pᵀ + γI)⁻¹ P Pᵀ passes only {100 * share1:.0f} % and {100 * share2:.0f} % of the commanded "
            "acceleration to the plant. The other part, −γv of (9), is left to the lumped disturbance that "
            "the observer estimates; the observer then has to supply most of the control, through a loop "
            "whose gain is that same small share. Under the 24 V saturation the observer keeps integrating "
            "the saturation error Δu (nothing in (18)–(19) stops it), Ξ̂ and u wind up and the loop is lost. "
            "Case 2 has no observer, hence no windup: it tracks, with errors of degrees.",
            "",
        ]
    lines += ["## 2. The smallest change that reproduces the claims", "",
              "Each design parameter changed alone (F, k1 and k2 on both axes together), case 1 and case 2 "
              "with the same change:", "",
              _table(["parameter", "value (printed)", "case 1 RMS p / y [deg]", "case 2 RMS p / y [deg]",
                      "steady ≤ 0.01°", "≤ 24 V", "≥ 5× better", "all"],
                     [[label, f"{value:g} ({PRINTED[label]:g})",
                       f"{_fmt(a.steady('pitch'))} / {_fmt(a.steady('yaw'))}",
                       f"{_fmt(b.steady('pitch'))} / {_fmt(b.steady('yaw'))}",
                       yes(c["steady"]), yes(c["bounded"]), yes(c["better"]), yes(all(c.values()))]
                      for label, value, a, b, c in scan]), ""]
    if best:
        label, value, a, b, _ = best
        lines += [f"**The smallest change: {label} = {value:g} instead of {PRINTED[label]:g}** (the passing "
                  "value closest to the printed one, in ratio). With it case 1 tracks to "
                  f"{_fmt(a.steady('pitch'))}° / {_fmt(a.steady('yaw'))}° RMS, |sat(u)| stays ≤ "
                  f"{_fmt(a.max_sat)} V, and case 2 ({_fmt(b.steady('pitch'))}° / {_fmt(b.steady('yaw'))}°) is "
                  f"{_fmt(b.steady('pitch') / a.steady('pitch'))}× and {_fmt(b.steady('yaw') / a.steady('yaw'))}× "
                  "worse: every qualitative claim of Sec. 4 holds."
                  + (f" Why it works: with γ = {value:g} the share of the command reaching the plant rises to "
                     f"{100 * share1c:.0f} % / {100 * share2c:.0f} %, so the observer no longer has to carry the "
                     "control and does not wind up." if label == "gamma" else ""), "",
                  f"![case 1 changed]({figs['fig2c']})", "", f"![case 2 changed]({figs['fig3c']})", ""]
    else:
        lines += ["**No single-parameter change in the scan reproduces every claim.**", ""]

    lines += ["## 3. Ablation", "",
              f"Paper case 1 references and disturbance; plant mismatch = Ma +20 %, Kpp −20 %, Dy +50 % against "
              "the controller's nominal values.", "",
              _table(["parameters", "plant", "observer", "NN"] + METRIC_HEADER,
                     [[p, pl, "on" if o else "off", "on" if n else "off"] + _metrics_cells(r)
                      for p, pl, o, n, r in ablation]), ""]
    def nn_gain(params_label, plant_label, obs):
        on = next(r for p, pl, o, n, r in ablation if (p, pl, o, n) == (params_label, plant_label, obs, True))
        off = next(r for p, pl, o, n, r in ablation if (p, pl, o, n) == (params_label, plant_label, obs, False))
        return on, off
    if changed:
        findings = []
        for pl in ("nominal", "mismatch"):
            for obs in (True, False):
                on, off = nn_gain("changed", pl, obs)
                findings.append(f"{pl} plant, observer {'on' if obs else 'off'}: NN on {_fmt(on.steady('pitch'))}° / "
                                f"{_fmt(on.steady('yaw'))}°, off {_fmt(off.steady('pitch'))}° / {_fmt(off.steady('yaw'))}°")
        lines += ["What the NN contributes (changed parameters, steady RMS pitch / yaw): " + "; ".join(findings) + ".", ""]
    lines += ["## 4. When does the NN help?", "",
              "Where the NN has the most to do: no observer (the NN is the only compensation), the changed "
              "parameters, the mismatched plant; one NN design parameter at a time, NN on against NN off:", "",
              _table(["NN setting", "NN on RMS p / y [deg]", "NN off RMS p / y [deg]", "reduction p / y [%]"],
                     [[f"{k}" + ("" if v is None else f" = {v:g}"),
                       f"{_fmt(on.steady('pitch'))} / {_fmt(on.steady('yaw'))}",
                       f"{_fmt(off.steady('pitch'))} / {_fmt(off.steady('yaw'))}",
                       " / ".join(_fmt(100 * (1 - on.steady(a) / off.steady(a)), 3)
                                  if math.isfinite(on.steady(a)) and math.isfinite(off.steady(a)) else "-"
                                  for a in ("pitch", "yaw"))]
                      for k, v, on, off in nn_rows]), ""]
    best_nn = max(nn_rows, key=lambda x: (1 - x[2].steady("pitch") / x[3].steady("pitch"))
                  if math.isfinite(x[2].steady("pitch")) and math.isfinite(x[3].steady("pitch")) else -math.inf)
    red = 1 - best_nn[2].steady("pitch") / best_nn[3].steady("pitch")
    default_red = 1 - nn_rows[0][2].steady("pitch") / nn_rows[0][3].steady("pitch")
    lines += [f"With the default NN design the NN reduces the pitch error by {_fmt(100 * default_red, 3)} %. "
              f"The largest reduction in the study is {_fmt(100 * red, 3)} % "
              f"({best_nn[0]}{'' if best_nn[1] is None else f' = {best_nn[1]:g}'}). "
              + ("The NN measurably reduces the error only under these conditions; with the observer on, its "
                 "term is dwarfed by the observer's." if red > 0.1 else
                 "Evidence that, in this loop, the NN does not measurably reduce the tracking error: "
                 + _nn_evidence(nn_rows[0][2])), ""]

    lines += ["## 5. Scenarios beyond the paper, against an LQR + integral baseline", "",
              "`HeliLQRI`: LQR with integral action on the angles, designed on the linearisation at θ = 0 from "
              "the nominal parameters (Bryson weights: 1° of angle error, 0.2 rad/s of rate error, 0.01 rad·s "
              "of integrated error, 24 V), gravity feed-forward, integrators frozen while an input saturates. "
              "Same FMU interface; a scenario switches with `controller_fmu = \"HeliLQRI\"`.", "",
              _table(["scenario", "controller"] + METRIC_HEADER,
                     [[sc, r.label.split(": ")[1]] + _metrics_cells(r)
                      for sc, a, b, c in beyond for r in (a, b, c) if r is not None]), ""]
    for sc, _, _, _ in beyond:
        lines += [f"![{sc}]({figs[f'beyond_{sc}']})", ""]
    lines += ["Scenario files: `scenarios/paper_case1.toml`, `plant_mismatch.toml`, `step_setpoints.toml` "
              "(filtered set-point steps), `sensor_realism.toml` (4096 / 8192-count encoders, 1e-4 rad noise, "
              "rates from a 125 rad/s filtered derivative), `gust.toml` (a fan on from 15 s to 25 s). With "
              "quantised sensors the error metrics are those the controller sees (measured angles). Every "
              "run of this report is in [metrics.md](metrics.md) and `metrics.csv`.", ""]
    report = out / "report.md"
    (out / "report.md.part").write_text("\n".join(lines))
    os.replace(out / "report.md.part", report)
    if docs_dir is not None:
        docs = Path(docs_dir)
        figdir = docs / "reproduction"
        figdir.mkdir(parents=True, exist_ok=True)
        for name in set(figs.values()) | {"metrics.md", "metrics.csv"}:
            shutil.copyfile(out / name, figdir / name)
        text = report.read_text()
        for name in sorted(set(figs.values()) | {"metrics.md"}, key=len, reverse=True):
            text = text.replace(f"]({name})", f"](reproduction/{name})")
        (docs / "reproduction.md.part").write_text(text)
        os.replace(docs / "reproduction.md.part", docs / "reproduction.md")
    log(f"report: {report}")
    return report
