"""``drake-teleop dataset info DATASET``: a recorded LeRobot dataset at a glance (its
episodes, their lengths and success, and its features), as LeRobot itself loads it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from drake_teleop.recording.dataset import check_lerobot, dataset_summary

EPILOG = (
    "The dataset is loaded with lerobot's LeRobotDataset (local folder, no network); "
    "--json prints the same as one JSON object."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "action",
        choices=["info"],
        help="info: print the dataset's episodes (length, duration, success) and features",
    )
    parser.add_argument("dataset", type=Path, metavar="DATASET", help="the dataset folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")


def format_summary(summary: dict) -> str:
    """The text ``dataset info`` prints for a :func:`dataset_summary`."""
    episodes = summary["episodes"]
    ok = sum(1 for e in episodes if e["success"])
    lines = [
        f"{summary['root']}: {len(episodes)} episode(s), {summary['total_frames']} frames at "
        f"{summary['fps']} fps, robots {summary['robot_type']}, {ok} successful",
        "",
        f"{'episode':>7}  {'frames':>6}  {'duration':>8}  {'method':<9}  {'success':<7}  task",
    ]
    for e in episodes:
        success = {True: "yes", False: "no", None: "?"}[e["success"]]
        lines.append(
            f"{e['episode_index']:>7}  {e['length']:>6}  {e['duration_s']:>7.2f}s  "
            f"{e['method'] or '?':<9}  {success:<7}  {e['task']}"
        )
    lines += ["", "features:"]
    for key, ft in summary["features"].items():
        shape = " x ".join(str(n) for n in ft["shape"])
        lines.append(f"  {key:<34} {ft['dtype']:<8} {shape}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    check_lerobot()
    summary = dataset_summary(args.dataset)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0
