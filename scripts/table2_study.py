"""The deviations studies: what the Table II analog's numbers come from.

The studies are sweep specs shipped in ``studies/`` and run by the package's command,
one worker each (``drake-teleop sweep studies/STUDY.yaml --workers 1 --out
runs/studies/STUDY``); this script is a thin wrapper: ``run`` runs the named studies that
way, ``report`` prints the Markdown tables of DEVIATIONS.md from their results and draws
the figures, ``fits`` runs item 1's fit-only ablations (no simulation, not a sweep).

    python scripts/table2_study.py run controller_ablation camera_table2 camera_sensitivity
    python scripts/table2_study.py run reference_rate eval_latency
    python scripts/table2_study.py report --figures docs/figures
    python scripts/table2_study.py fits --out runs/deviations
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The deviations studies, by spec name (``studies/<name>.yaml``).
STUDIES = (
    "controller_ablation",
    "camera_table2",
    "camera_sensitivity",
    "reference_rate",
    "eval_latency",
)
METHODS = ("iterative", "nn", "direct")
PHASES = ("pregrasp", "approach", "close", "turn", "open", "retreat", "home")


def run(studies: list[str], runs: Path, workers: int) -> int:
    """``drake-teleop sweep studies/<s>.yaml --workers N --out <runs>/<s>`` for each."""
    from drake_teleop.cli import main as cli

    rc = 0
    for s in studies:
        spec = ROOT / "studies" / f"{s}.yaml"
        argv = ["sweep", str(spec), "--workers", str(workers), "--out", str(runs / s)]
        print("drake-teleop " + " ".join(argv[:1] + [f"studies/{s}.yaml"] + argv[2:]))
        rc = max(rc, cli.main(argv))
    return rc


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


# ----- item 1: the fitting deviations, measured on the fits alone -----
def fits(out: Path) -> dict:
    """Fit-only ablations on the valve scene (N_s = 1) and the toy scene (N_s = 10)."""
    import math

    from drake_teleop.mappings import (
        FlowMapping,
        IterativeMapping,
    )
    from drake_teleop.mappings.iterative import _fit_kernels as fit_kern
    from drake_teleop.mappings.iterative import _kernels as kern
    from drake_teleop.mappings.iterative._fit import _rho2_interval
    from drake_teleop.tasks.toy2d import scene as toy2d
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve.scene.geometry import grasp_transforms, transforms_to_poses

    scenes = {}
    sc = valve_scene.load_scene("default")
    scenes["valve"] = (
        transforms_to_poses(grasp_transforms(sc, "local")),
        transforms_to_poses(grasp_transforms(sc, "remote")),
    )
    loc, rem, _ = toy2d.toy_poses(10)
    scenes["toy10"] = (loc, rem)
    res = {}
    for name, (loc, rem) in scenes.items():
        r = {}
        base = IterativeMapping.fit(loc, rem)
        r["iterative_default"] = _report(base)
        # The paper's tolerance on d = half the rotation angle: 0.025 on d is 0.05 rad.
        r["iterative_tol_on_d"] = _report(
            IterativeMapping.fit(loc, rem, orientation_tolerance=0.05)
        )
        r["iterative_no_patience"] = _report(IterativeMapping.fit(loc, rem, patience=None))
        # The printed v2 = (qhat * conj(q'))^beta2: the kernel loop with beta2 negated.
        Zx = np.array(loc.positions, dtype=float, order="C")
        Zq = np.array(loc.quaternions, dtype=float, order="C")
        Bx = np.ascontiguousarray(rem.positions, dtype=float)
        Bq = np.ascontiguousarray(rem.quaternions, dtype=float)
        lo, hi = _rho2_interval(Zx)
        L = np.zeros((2000, kern.layer_columns(loc.dim)))
        stats = np.array([0.0, 0.0, 0.0, np.inf, -1.0, 0.0])
        Wq = np.ones(len(Zx))  # every point's orientation counts (no via-points here)
        K = fit_kern.fit_layers(
            Zx, Zq, Bx, Bq, Wq, L, 0, 2000, 0.6, 0.95, -0.9, 1e-3, 0.025,
            math.log(lo), math.log(hi), 0, stats,
        )  # fmt: skip
        q0 = np.degrees(np.mean(_angles(np.asarray(loc.quaternions), np.asarray(rem.quaternions))))
        r["iterative_printed_v2"] = {
            "layers": int(K),
            "position_error_m": float(stats[0]),
            "orientation_error_rad": float(stats[1]),
            "converged": bool(stats[0] <= 1e-3 and stats[1] <= 0.025),
            "initial_mean_angle_deg": float(q0),
        }
        # The flow on the valve scene only: the toy scene's Adam-only fit is in
        # BENCHMARKS.md (28.9 s, 6324 steps), and under this machine's load a wall-clock
        # budget would cut it short.
        flows = (("flow_default", {}), ("flow_no_polish", {"polish": False}))
        for label, kw in flows if name == "valve" else ():
            t0 = time.perf_counter()
            f = FlowMapping.fit(loc, rem, progress=False, max_seconds=300, **kw)
            r[label] = {**_report(f), "wall_s": time.perf_counter() - t0}
        res[name] = r
        print(name, json.dumps(r, indent=1))
    (out / "fits.json").write_text(json.dumps(_jsonable(res), indent=1))
    return res


def _angles(qa, qb):
    d = np.abs(np.sum(qa * qb, axis=1))
    return 2 * np.arccos(np.clip(d, 0, 1))


def _report(m) -> dict:
    r = m.fit_report
    return {
        "position_error_m": r.position_error_m,
        "orientation_error_rad": r.orientation_error_rad,
        "converged": r.converged,
        "kernels": r.kernels,
        "iterations": r.iterations,
        "train_time_s": r.train_time_s,
    }


# ----- report: the tables of DEVIATIONS.md from the sweeps' results -----
def _rows(runs: Path, study: str):
    """The ``ok`` rows of a study's ``results.parquet`` (``None`` if it was not run)."""
    import pandas as pd

    path = runs / study / "results.parquet"
    if not path.is_file():
        return None
    from drake_teleop.sweep.grid_keys import ALIASES

    frame = pd.read_parquet(path)
    # A spec keyed by config paths (run.local_joint_damping): its columns by the short
    # names (the options' names) used below, which older results have.
    short = {
        f"grid.{paths[0]}": f"grid.{name}"
        for name, (paths, convert) in ALIASES.items()
        if len(paths) == 1 and convert is None
    }
    frame = frame.rename(columns=short)
    return frame[frame.status == "ok"]


def _pm(values, scale=1.0, digits=2) -> str:
    v = scale * np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "-"
    if v.size == 1:  # one trial: no spread to report
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} +- {v.std():.{digits}f}"


def _groups(frame, keys):
    """``[(method, {key: value}, rows)]`` in method order, then grid order."""
    out = []
    for method in METHODS:
        mine = frame[frame.method == method]
        if mine.empty:
            continue
        cols = [f"grid.{k}" for k in keys]
        for values, g in mine.groupby(cols, sort=True) if cols else [((), mine)]:
            values = values if isinstance(values, tuple) else (values,)
            out.append((method, dict(zip(keys, values, strict=True)), g))
    return out


def _phase_cells(g) -> list[str]:
    return [
        _pm(g[f"force_by_phase_n.{p}"]) if f"force_by_phase_n.{p}" in g else "-" for p in PHASES
    ]


def _header(cols) -> str:
    return "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols)


def _common(g) -> list[str]:
    return [
        str(len(g)),
        _pm(g.duration_s, digits=1),
        _pm(g.force_mean_n),
        *_phase_cells(g),
        _pm(g.tracking_error_m, 1e3, 1),
        f"{g.all_remote_turned.astype(bool).mean():.0%}",
    ]


_COMMON = ["trials", "duration s", "force N", *PHASES, "tracking mm", "success"]


def _paired(frame, method, g) -> str:
    """Force minus the same method's and trial's force at the defaults (joint damping 1,
    posture spring 2): mean +- std over the trials, so the trials' spread cancels."""
    base = frame[
        (frame.method == method)
        & (frame["grid.local_joint_damping"] == 1.0)
        & (frame["grid.local_posture_stiffness"] == 2.0)
    ].set_index("trial")
    mine = g.set_index("trial")
    common = mine.index.intersection(base.index)
    return _pm(mine.loc[common, "force_mean_n"] - base.loc[common, "force_mean_n"])


def _task_angles(g) -> np.ndarray:
    """Every task valve's final remote angle (deg) over the rows (one per trial)."""
    cols = [c for c in g.columns if c.startswith("task_valves.")]
    out = []
    for _, row in g.iterrows():
        for col in cols:
            if np.isfinite(row[col]):
                out.append(row[f"remote_valve_angles_deg.{int(row[col])}"])
    return np.asarray(out, dtype=float)


def _camera_cells(g) -> list[str]:
    a = _task_angles(g)
    return [
        _pm(g["camera.corrections"], digits=1),
        str(int(g["camera.regrasps"].sum())),
        f"{a.min():.1f} to {a.max():.1f}",
    ]


def report(runs: Path, figures: Path | None) -> None:
    print(f"Mean +- std across trials; from {runs}/<study>/results.parquet.")
    ctrl = _rows(runs, "controller_ablation")
    if ctrl is not None:
        print("\n### Controller ablation\n")
        print(_header(["method", "joint damping", "posture spring", *_COMMON, "force - default N"]))
        for method, p, g in _groups(ctrl, ["local_joint_damping", "local_posture_stiffness"]):
            spring = "on" if p["local_posture_stiffness"] else "off"
            cells = [method, f"{p['local_joint_damping']:g}", spring, *_common(g)]
            print("| " + " | ".join([*cells, _paired(ctrl, method, g)]) + " |")
    cam = _rows(runs, "camera_table2")
    if cam is not None:
        print("\n### Camera operator, Table II analog\n")
        cols = ["method", *_COMMON, "corrections", "re-grasps", "remote angle deg"]
        print(_header(cols))
        for method, _, g in _groups(cam, []):
            print("| " + " | ".join([method, *_common(g), *_camera_cells(g)]) + " |")
    sens = _rows(runs, "camera_sensitivity")
    if sens is not None:
        print("\n### Perception-error sensitivity\n")
        cols = ["method", "error scale", *_COMMON, "corrections", "re-grasps", "remote angle deg"]
        print(_header(cols))
        for method, p, g in _groups(sens, ["perception_scale"]):
            cells = [method, f"{p['perception_scale']:g}", *_common(g), *_camera_cells(g)]
            print("| " + " | ".join(cells) + " |")
    rate = _rows(runs, "reference_rate")
    if rate is not None:
        print("\n### Reference rate\n")
        print(_header(["method", "rate Hz", *_COMMON, "max tracking mm"]))
        for method, p, g in _groups(rate, ["reference_rate_hz"]):
            cells = [method, f"{p['reference_rate_hz']:g}", *_common(g)]
            print("| " + " | ".join([*cells, _pm(g.tracking_error_max_m, 1e3, 1)]) + " |")
    lat = _rows(runs, "eval_latency")
    if lat is not None:
        print("\n### Evaluation latency\n")
        print(_header(["method", "latency", "update rate Hz", *_COMMON]))
        for method, p, g in sorted(
            _groups(lat, ["eval_latency"]), key=lambda x: (x[0], _latency_ms(x[1], x[2]))
        ):
            ms = _latency_ms(p, g)
            label = p["eval_latency"] if p["eval_latency"] in ("none", "measured") else f"{ms} ms"
            cells = [method, label, f"{1e3 / max(10.0, ms):.1f}", *_common(g)]
            print("| " + " | ".join(cells) + " |")
    if figures is not None:
        figures.mkdir(parents=True, exist_ok=True)
        for name, frame, draw in (
            ("camera_sensitivity", sens, _sensitivity_figure),
            ("reference_rate", rate, _rate_figure),
            ("eval_latency", lat, _latency_figure),
        ):
            if frame is not None:
                path = figures / f"{name}.png"
                draw(frame, path)
                print(f"\nwrote {path}")


def _latency_ms(point, g) -> float:
    lab = point["eval_latency"]
    if lab == "none":
        return 0.0
    if lab == "measured":
        return float(g.mapping_eval_ms.mean())
    return float(lab)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _sensitivity_figure(frame, path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    ax = axes.ravel()
    for method, groups in _by_method(_groups(frame, ["perception_scale"])):
        s = [p["perception_scale"] for p, _ in groups]
        d = [g.duration_s.to_numpy(float) for _, g in groups]
        ax[0].errorbar(
            s, [x.mean() for x in d], yerr=[x.std() for x in d], fmt="o-", capsize=3, label=method
        )
        ok = [100 * g.all_remote_turned.astype(bool).mean() for _, g in groups]
        ax[1].plot(s, ok, "o-", label=method)
        # Median and full range: a few over- or under-turned valves would swamp a std.
        a = [_task_angles(g) for _, g in groups]
        med = np.array([np.median(x) for x in a])
        rng = [med - [x.min() for x in a], [x.max() for x in a] - med]
        ax[2].errorbar(s, med, yerr=rng, fmt="o-", capsize=3, label=method)
        c = [g["camera.corrections"].to_numpy(float) for _, g in groups]
        ax[3].plot(s, [x.mean() for x in c], "o-", label=method)
    n = int(frame.groupby(["method", "grid.perception_scale"]).size().min())
    ax[0].set_ylabel("task duration, one valve (s)")
    ax[0].set_title("duration (mean +- std)", fontsize=10)
    ax[1].set_ylabel("trials (%)")
    ax[1].set_title("success: remote valve turned >= 85 deg", fontsize=10)
    ax[1].set_ylim(-5, 105)
    ax[2].set_ylabel("remote valve angle (deg)")
    ax[2].set_title("angle reached (median, min to max)", fontsize=10)
    ax[2].axhline(85, color="k", lw=0.7, ls=":")
    ax[3].set_ylabel("per trial (mean)")
    ax[3].set_title("corrective sub-movements", fontsize=10)
    for a in ax:
        a.set_xlabel("perception error scale (1: 10 mm depth, 3 mm lateral, 3 deg std)", fontsize=8)
        a.legend(fontsize=8)
    fig.suptitle(
        f"Camera operator: sensitivity to perception error ({n} one-valve trials per point)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _by_method(groups):
    out = {}
    for method, p, g in groups:
        out.setdefault(method, []).append((p, g))
    return list(out.items())


def _rate_figure(frame, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    for method, groups in _by_method(_groups(frame, ["reference_rate_hz"])):
        hz = [p["reference_rate_hz"] for p, _ in groups]
        ax[0].semilogx(hz, [g.force_mean_n.mean() for _, g in groups], "o-", label=method)
        ax[1].semilogx(hz, [1e3 * g.tracking_error_m.mean() for _, g in groups], "o-", label=method)
    ax[0].set_ylabel("mean operator force (N)")
    ax[1].set_ylabel("mean remote tracking error (mm)")
    for a in ax:
        a.set_xlabel("reference rate (Hz)")
        a.legend(fontsize=8)
    fig.suptitle("Reference rate, one valve")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _latency_figure(frame, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    for method, groups in _by_method(_groups(frame, ["eval_latency"])):
        pts = sorted(
            (_latency_ms(p, g), g.force_mean_n.mean())
            for p, g in groups
            if p["eval_latency"] != "measured"
        )
        x, f = zip(*pts, strict=True)
        ax.semilogx(np.maximum(x, 0.1), f, "o-", label=method)
    ax.set_xlabel("evaluation latency (ms; 'none' drawn at 0.1)")
    ax.set_ylabel("mean operator force (N)")
    ax.set_title("Operator force vs the paper's Table I evaluation times")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run studies with drake-teleop sweep")
    r.add_argument("studies", nargs="+", choices=STUDIES, metavar="STUDY")
    r.add_argument("--workers", type=int, default=1)
    for q in (r, sub.add_parser("report", help="tables and figures from the results")):
        q.add_argument("--runs", type=Path, default=Path("runs/studies"))
    sub.choices["report"].add_argument(
        "--figures", type=Path, default=None, help="write the PNGs here"
    )
    f = sub.add_parser("fits", help="item 1's fit-only ablations (no simulation)")
    f.add_argument("--out", type=Path, default=Path("runs/deviations"))
    a = p.parse_args(argv)
    if a.command == "run":
        return run(a.studies, a.runs, a.workers)
    if a.command == "report":
        report(a.runs, a.figures)
        return 0
    a.out.mkdir(parents=True, exist_ok=True)
    fits(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
