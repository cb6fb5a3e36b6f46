"""A figure of one source demonstration and several of its transports, and the study's
table, from ``drake-teleop transport``'s output.

Reads the source episode (``SOURCE``, the recorded dataset) and ``OUT/dataset`` (the
transported episodes) and draws the remote end effector's path of the source and of the
first ``--show`` layouts' transports by each method, in 3D, with each layout's valve
grasps; prints the per-method table (success, largest end-effector and hand-target
accelerations, task time) from ``OUT/summary.json``.

    python scripts/transport_figure.py runs/rec1/dataset runs/t50 \
        --png docs/figures/transport_paths.png
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drake_teleop.common.config_io import load_typed_text  # noqa: E402
from drake_teleop.recording.dataset import load_dataset, read_episode_metadata  # noqa: E402
from drake_teleop.recording.episode_data import columns, episode_frames  # noqa: E402
from drake_teleop.recording.features import STATE  # noqa: E402
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig  # noqa: E402
from drake_teleop.tasks.valve.scene.geometry import grasp_transforms  # noqa: E402

COLORS = {"iterative": "tab:blue", "nn": "tab:green", "rigid": "tab:orange"}


def _remote_path(ds, k: int) -> np.ndarray:
    frames = episode_frames(ds, k)
    return frames[STATE][:, columns(ds, STATE, "remote_ee_pose", ("x", "y", "z"))]


def _grasps(meta: dict) -> np.ndarray:
    """The remote grasps of the valves the episode turns."""
    scene = load_typed_text(ValveSceneConfig, meta["scene_yaml"], "scene_yaml", what="scene")
    X = grasp_transforms(scene, "remote")
    return np.array([X[i].translation() for i in meta["metrics"]["task_valves"]])


def _percentile(values, q):
    return float(np.percentile(values, q)) if values else float("nan")


def table(summary: dict) -> str:
    """The study's table (one row per method and baseline) as Markdown."""
    rows = [
        "| | layouts | success | largest ee acceleration, median (5-95 %) | largest target "
        "acceleration, median | task time, median |",
        "|---|---|---|---|---|---|",
    ]
    for name, e in summary["entries"].items():
        runs = e.get("runs", [])
        acc = [r["max_ee_accel"] for r in runs if "max_ee_accel" in r]
        target = [r["max_target_accel"] for r in runs if "max_target_accel" in r]
        times = [r["sim_time_s"] for r in runs if r.get("sim_time_s") is not None]
        ok = sum(bool(r["success"]) for r in runs)
        rows.append(
            f"| {name} | {len(runs)} | {ok}/{len(runs)} | {_percentile(acc, 50):.2f} "
            f"({_percentile(acc, 5):.2f}-{_percentile(acc, 95):.2f}) m/s^2 | "
            f"{_percentile(target, 50):.2f} m/s^2 | {_percentile(times, 50):.2f} s |"
        )
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="the recorded dataset (the source episode)")
    ap.add_argument("out", type=Path, help="drake-teleop transport's --out")
    ap.add_argument("--episode", type=int, default=0, help="the source episode (0)")
    ap.add_argument("--show", type=int, default=4, help="layouts drawn (4)")
    ap.add_argument("--png", type=Path, default=Path("transport_paths.png"))
    args = ap.parse_args()

    summary = json.loads((args.out / "summary.json").read_text())
    print(table(summary))

    src = load_dataset(args.source)
    src_meta = {m["episode_index"]: m for m in read_episode_metadata(args.source)}[args.episode]
    ds = load_dataset(args.out / "dataset")
    metas = read_episode_metadata(args.out / "dataset")
    fig = plt.figure(figsize=(11, 5))
    names = [n for n in COLORS if n in summary["entries"]]
    for col, name in enumerate(names):
        ax = fig.add_subplot(1, len(names), col + 1, projection="3d")
        p = _remote_path(src, args.episode)
        ax.plot(*p.T, color="black", lw=2.0, label="source")
        g = _grasps(src_meta)
        ax.scatter(*g.T, color="black", marker="s", s=30)
        shown = 0
        for m in metas:
            if m["transport"]["method"] != name or shown >= args.show:
                continue
            p = _remote_path(ds, m["episode_index"])
            label = "transported" if shown == 0 else None
            ax.plot(*p.T, color=COLORS[name], lw=1.0, alpha=0.8, label=label)
            ax.scatter(*_grasps(m).T, color=COLORS[name], marker="s", s=20)
            shown += 1
        ax.set_title(f"{name}: source and {shown} layouts")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle("Remote end-effector paths; squares: each layout's grasp of the turned valve")
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
