"""A sweep folder's files: the rows (``results.parquet``, ``results.csv``), the spec it
holds, the aggregate (``aggregate.md``, ``aggregate.json``) and the plots."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from drake_teleop.common.errors import InputError
from drake_teleop.common.out_dir import check_out_dir, make_out_dir
from drake_teleop.sweep.sweep_config import SweepSpec
from drake_teleop.tasks.pick.trials import summarize_task
from drake_teleop.tasks.valve.metrics import summarize

#: Columns every row has, before the grid and the metrics.
ID_COLUMNS = ("sweep", "trial_id", "scene", "method", "trial", "seed", "status", "error")
#: Metrics aggregated per method and grid point (``summarize`` keys of the valve summary).
AGGREGATE_METRICS = (
    ("duration_s", "duration (s)"),
    ("interaction_force_n", "operator force (N)"),
    ("tracking_error_m", "remote tracking error (m)"),
    ("success_rate", "success rate"),
    ("real_time_factor", "real-time factor"),
)
#: A pick-and-place sweep's (``summarize_task`` keys of the pick-and-place summary).
PICK_AGGREGATE_METRICS = (
    ("duration_s", "duration (s)"),
    ("interaction_force_n", "operator force (N)"),
    ("placement_error_m", "remote placement error (m)"),
    ("success_rate", "success rate"),
)


def aggregate_metrics(spec: SweepSpec) -> tuple[tuple[str, str], ...]:
    """The ``(summary key, label)`` pairs of the aggregate of ``spec``'s runner."""
    return PICK_AGGREGATE_METRICS if spec.runner == "pick" else AGGREGATE_METRICS


class SweepFolderError(InputError):
    """The output folder holds another sweep, or results that cannot be read."""


class Results:
    """The rows of a sweep folder: ``results.parquet`` (typed) and ``results.csv``, both
    rewritten atomically (temporary file, then rename) after each finished trial."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.rows: list[dict] = []
        parquet = self.out / "results.parquet"
        if parquet.is_file():
            import pandas as pd

            try:
                frame = pd.read_parquet(parquet)
            except Exception as e:
                raise SweepFolderError(f"{parquet} cannot be read ({e}); use another --out") from e
            self.rows = [
                {k: v for k, v in r.items() if not _missing(v)} for r in frame.to_dict("records")
            ]

    def drop_failed(self) -> None:
        """Forget the failed trials' rows (they are run again)."""
        self.rows = [r for r in self.rows if r.get("status") == "ok"]

    def done(self) -> set[str]:
        return {r["trial_id"] for r in self.rows}

    def add(self, row: dict) -> None:
        self.rows.append(row)
        self.write()

    def frame(self):
        import pandas as pd

        frame = pd.DataFrame(self.rows)
        first = [c for c in ID_COLUMNS if c in frame]
        grid = sorted(c for c in frame if c.startswith("grid."))
        rest = [c for c in frame if c not in first and c not in grid]
        return frame[first + grid + rest]

    def write(self) -> None:
        frame = self.frame()
        for name, write in (
            ("results.parquet", lambda p: frame.to_parquet(p, index=False)),
            ("results.csv", lambda p: frame.to_csv(p, index=False)),
        ):
            tmp = self.out / f".{name}.tmp"
            write(tmp)
            os.replace(tmp, self.out / name)


def _missing(v) -> bool:
    try:
        return v is None or (isinstance(v, float) and v != v)
    except TypeError:
        return False


def check_folder(out: Path, spec: SweepSpec) -> None:
    """The folder is new, or holds this very sweep (then it resumes)."""
    out = check_out_dir(out, error=SweepFolderError)
    spec_file = out / "spec.json"
    if spec_file.is_file():
        try:
            saved = json.loads(spec_file.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise SweepFolderError(
                f"{spec_file} cannot be read ({e}); give a new --out to run this sweep"
            ) from None
        if saved != spec.as_dict():
            name = saved.get("name") if isinstance(saved, dict) else None
            raise SweepFolderError(
                f"{out} holds another sweep ({name!r}, a different spec); "
                "give a new --out to run this one"
            )
    elif out.is_dir() and any(out.iterdir()):
        raise SweepFolderError(f"{out} is not empty and holds no sweep; give a new --out")
    make_out_dir(out, error=SweepFolderError)
    tmp = out / ".spec.json.tmp"
    tmp.write_text(json.dumps(spec.as_dict(), indent=2))
    os.replace(tmp, spec_file)


def _trial_metrics(out: Path, row: dict) -> dict | None:
    folder = out / "trials" / f"{row['method']}-{int(row['trial']):03d}-{row['trial_id']}"
    path = folder / "summary.json"
    if row.get("status") != "ok" or not path.is_file():
        return None
    return json.loads(path.read_text())["trial_metrics"][row["method"]][0]


def aggregate(out: Path, spec: SweepSpec, results: Results) -> list[dict]:
    """Per scene (task), method and grid point: the valve summary (``summarize``, the same
    statistics ``drake-teleop valve`` prints) of its finished trials, or a pick-and-place
    sweep's the pick-and-place summary (``summarize_task``, as ``drake-teleop run TASK``
    writes: ``success_rate``, ``duration_s``, ``interaction_force_n``,
    ``placement_error_m``...)."""

    groups: dict[tuple, dict] = {}
    for row in results.rows:
        point = {k[5:]: row[k] for k in row if k.startswith("grid.")}
        key = (row["scene"], row["method"], json.dumps(point, sort_keys=True, default=str))
        g = groups.setdefault(
            key,
            {
                "scene": row["scene"],
                "method": row["method"],
                "point": point,
                "metrics": [],
                "failed": 0,
            },
        )
        metrics = _trial_metrics(out, row)
        if metrics is None:
            g["failed"] += 1
        else:
            if spec.runner == "pick":  # its folder's runner ran it as trial 0 of one
                metrics = {**metrics, "trial_index": int(row["trial"])}
            g["metrics"].append((int(row["trial"]), metrics))
    rows = []
    for g in groups.values():
        trials = [m for _, m in sorted(g["metrics"], key=lambda x: x[0])]
        summarized = summarize_task if spec.runner == "pick" else summarize
        summary = summarized(g["method"], trials) if trials else None
        rows.append(
            {
                **{k: g[k] for k in ("scene", "method", "point", "failed")},
                "ok": len(trials),
                "summary": summary,
                # The pick-and-place runner's script has no phases.
                "force_by_phase_n": phase_forces(trials) if spec.runner == "valve" else {},
            }
        )
    return rows


def phase_forces(trials: list[dict]) -> dict:
    """``{label: {"mean", "std", "trials"}}``: each script phase's mean operator force
    (``force_by_phase_n`` of a trial's metrics), mean and std across the trials that have
    that phase, phases in script order; ``"task"`` is the whole task's mean force."""
    import numpy as np

    out = {}
    per_trial = [t.get("force_by_phase_n") or {} for t in trials]
    series = {"task": [t["force_mean_n"] for t in trials]} if trials else {}
    for label in dict.fromkeys(k for d in per_trial for k in d):
        series[label] = [d[label] for d in per_trial if label in d]
    for label, values in series.items():
        v = np.asarray(values, dtype=float)
        out[label] = {"mean": float(v.mean()), "std": float(v.std()), "trials": int(v.size)}
    return out


def _fmt(stat) -> str:
    if isinstance(stat, dict) and stat.get("mean") is not None:
        return f"{stat['mean']:.3g} +- {stat.get('std') or 0.0:.2g}"
    if isinstance(stat, int | float):
        return f"{stat:.3g}"
    return "-"


def write_aggregate(
    out: Path,
    spec: SweepSpec,
    results: Results,
    *,
    stopped: str | None = None,
    planned: int | None = None,
) -> list[Path]:
    """``aggregate.md``, ``aggregate.json``, ``status.json`` and one PNG per grid axis with
    several values.

    Args:
        stopped: the signal that stopped the sweep (``"SIGTERM"``), or ``None``: the
            aggregate covers the rows that exist and says it is incomplete.
        planned: the sweep's trial count (default: the rows').
    """
    rows = aggregate(out, spec, results)
    planned = len(results.rows) if planned is None else planned
    status = {
        "complete": stopped is None and len(results.rows) >= planned,
        "stop_reason": None if stopped is None else f"interrupted ({stopped})",
        "trials": planned,
        "rows": len(results.rows),
    }
    axes = list(spec.grid)
    metrics = aggregate_metrics(spec)
    first = "scene" if spec.runner == "valve" else "task"
    head = [first, "method", *axes, "ok", "failed", *(label for _, label in metrics)]
    lines = [
        f"# Sweep {spec.name}: mean +- std per method and grid point",
        "",
        f"{spec.trials} trial(s) per method and grid point, seed {spec.seed}, "
        + (
            f"valves {spec.valves or 'all'}."
            if spec.runner == "valve"
            else "pick-and-place runner, ideal scripted operator."
        ),
        "",
        *(
            [
                f"**Incomplete**: interrupted by {stopped} with {len(results.rows)} of "
                f"{planned} trials done; the same command resumes.",
                "",
            ]
            if stopped
            else []
        ),
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        s = r["summary"] or {}
        cells = [
            Path(r["scene"]).stem,
            r["method"],
            *(str(r["point"].get(a, "-")) for a in axes),
            str(r["ok"]),
            str(r["failed"]),
            *(_fmt(s.get(key)) for key, _ in metrics),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += _phase_table(rows, axes)
    paths = []
    for name, text in (
        ("aggregate.md", "\n".join(lines) + "\n"),
        ("aggregate.json", json.dumps(rows, indent=2, default=str)),
        ("status.json", json.dumps(status, indent=2)),
    ):
        tmp = out / f".{name}.tmp"
        tmp.write_text(text)
        os.replace(tmp, out / name)
        paths.append(out / name)
    paths += _plots(out, spec, rows)
    return paths


def _phase_table(rows: list[dict], axes: list[str]) -> list[str]:
    """Markdown lines of the operator force per phase of the script (mean +- std across
    trials); none when no trial has phases."""
    phases = list(dict.fromkeys(k for r in rows for k in r["force_by_phase_n"] if k != "task"))
    if not phases:
        return []
    head = ["scene", "method", *axes, "ok", "task", *phases]
    lines = [
        "",
        "Operator force per phase of the script (N), mean +- std across trials; `task` is "
        "the mean over the whole task (the std here is across trials, not over time).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        forces = r["force_by_phase_n"]
        cells = [
            Path(r["scene"]).stem,
            r["method"],
            *(str(r["point"].get(a, "-")) for a in axes),
            str(r["ok"]),
            *(_fmt(forces.get(label)) for label in ("task", *phases)),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _plots(out: Path, spec: SweepSpec, rows: list[dict]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    paths = []
    metrics = aggregate_metrics(spec)
    for axis in [a for a, v in spec.grid.items() if len(v) > 1]:
        fig, axs = plt.subplots(1, len(metrics), figsize=(4 * len(metrics), 3.4))
        for method in spec.methods:
            mine = [
                r for r in rows if r["method"] == method and r["summary"] and axis in r["point"]
            ]
            if not mine:
                continue
            values = [v for v in spec.grid[axis] if any(r["point"][axis] == v for r in mine)]
            for ax, (key, label) in zip(axs, metrics, strict=True):
                means = []
                for v in values:
                    stats = [r["summary"].get(key) for r in mine if r["point"][axis] == v]
                    vals = [s["mean"] if isinstance(s, dict) else s for s in stats]
                    vals = [x for x in vals if x is not None]
                    means.append(np.mean(vals) if vals else np.nan)
                ax.plot([str(v) for v in values], means, "o-", label=method)
                ax.set_title(label, fontsize=9)
                ax.set_xlabel(axis)
        axs[0].legend(fontsize=8)
        fig.suptitle(f"{spec.name}: metrics against {axis} (mean over the other axes)")
        fig.tight_layout()
        path = out / f"sweep_{axis}.png"
        tmp = out / f".sweep_{axis}.tmp.png"
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        os.replace(tmp, path)
        paths.append(path)
    return paths


#: Metric names (any part of a field's path) that depend on the wall clock, not on the
#: simulation: two runs of the same trials differ there.
CLOCK_FIELDS = ("wall", "real_time", "cpu", "eval_ms", "fit_wall", "train_time")


def compare_summaries(a, b, path: str = "") -> tuple[list[str], int]:
    """Where two summaries (nested dicts and lists of metrics, as ``summary.json`` or
    ``aggregate.json`` hold them) differ: floats to 1e-9 (NaN equals NaN), everything else
    exactly, fields whose path names a :data:`CLOCK_FIELDS` entry skipped.

    Returns:
        ``(differences, compared)``: one line per difference (its path and both values)
        and the number of leaf values compared.
    """
    if any(c in path for c in CLOCK_FIELDS):
        return [], 0
    if isinstance(a, dict) and isinstance(b, dict):
        diffs = [f"{path}: keys {sorted(set(a) ^ set(b))}"] if set(a) != set(b) else []
        n = 0
        for k in a.keys() & b.keys():
            d, m = compare_summaries(a[k], b[k], f"{path}.{k}")
            diffs += d
            n += m
        return diffs, n
    if isinstance(a, list) and isinstance(b, list):
        diffs = [f"{path}: lengths {len(a)} != {len(b)}"] if len(a) != len(b) else []
        n = 0
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            d, m = compare_summaries(x, y, f"{path}[{i}]")
            diffs += d
            n += m
        return diffs, n
    if isinstance(a, float) and isinstance(b, float):
        same = math.isclose(a, b, rel_tol=0, abs_tol=1e-9) or (a != a and b != b)
    else:
        same = a == b
    return ([] if same else [f"{path}: {a!r} != {b!r}"]), 1


__all__ = [
    "AGGREGATE_METRICS",
    "ID_COLUMNS",
    "PICK_AGGREGATE_METRICS",
    "CLOCK_FIELDS",
    "Results",
    "SweepFolderError",
    "aggregate",
    "aggregate_metrics",
    "check_folder",
    "compare_summaries",
    "phase_forces",
    "write_aggregate",
]
