"""``drake-teleop replay DATASET [--episode K]``: re-simulate a recorded episode (of
``drake-teleop valve`` or of ``drake-teleop run`` on a pick-and-place task) from its
recorded actions (the operator's hand target and gripper command) on the recorded task,
robots and mapping, and report how closely it follows the recording."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

from drake_teleop.cli.options.values import non_negative_int
from drake_teleop.recording.dataset import check_lerobot
from drake_teleop.tasks.pick.replay import open_pick_metadata, replay_pick_episode
from drake_teleop.tasks.valve.episodes.replay import replay_episode

EPILOG = (
    "Compares, over the recorded frames, the remote and local end-effector paths (RMS "
    "and largest position error) and each task valve's angle (largest difference), or a "
    "pick-and-place episode's remote objects' poses (largest difference) and placement "
    "errors (recorded and replayed), with the recording. Exit 0 either way; --json "
    "prints the report as one JSON object."
)

#: What a replay of a simulated episode is expected to stay within.
PATH_TOLERANCE_M = 1e-3
ANGLE_TOLERANCE_DEG = 1.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", type=Path, metavar="DATASET", help="the dataset folder")
    parser.add_argument(
        "--episode",
        type=non_negative_int,
        default=0,
        metavar="K",
        help="the episode to replay (default: 0)",
    )
    parser.add_argument(
        "--meshcat", action="store_true", help="show the replay in Meshcat (localhost)"
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def format_report(report) -> str:
    """The lines ``replay`` prints for a
    :class:`~drake_teleop.tasks.valve.episodes.replay.ReplayReport`."""
    within = (
        report.remote_path_rms_m <= PATH_TOLERANCE_M
        and max(report.valve_angle_error_deg.values(), default=0.0) <= ANGLE_TOLERANCE_DEG
    )
    lines = [
        f"episode {report.episode} ({report.method} mapping), {report.frames} frames, "
        f"replayed {report.sim_time_s:.2f} s simulated in {report.wall_time_s:.1f} s",
        f"  remote end-effector path: RMS {1e3 * report.remote_path_rms_m:.3f} mm, "
        f"largest {1e3 * report.remote_path_max_m:.3f} mm",
        f"  local end-effector path:  RMS {1e3 * report.local_path_rms_m:.3f} mm",
    ]
    for name, err in report.valve_angle_error_deg.items():
        rec, rep = report.final_valve_angles_deg[name]
        lines.append(
            f"  remote {name}: final {rec:.2f} deg recorded, {rep:.2f} deg replayed; largest "
            f"difference {err:.3f} deg"
        )
    lines.append(
        f"  success: recorded {report.recorded_success}, replayed {report.replayed_success}; "
        f"within {1e3 * PATH_TOLERANCE_M:g} mm RMS and {ANGLE_TOLERANCE_DEG:g} deg: "
        f"{'yes' if within else 'no'}"
    )
    return "\n".join(lines)


def format_pick_report(report) -> str:
    """The lines ``replay`` prints for a
    :class:`~drake_teleop.tasks.pick.replay.PickReplayReport`."""

    def placed(errors_m, errors_deg, i) -> str:
        if errors_m[i] is None:
            return "-"
        return f"{1e3 * errors_m[i]:.2f} mm {errors_deg[i]:.2f} deg"

    e_m, e_deg = report.placement_error_m, report.placement_error_deg
    # The placements are compared at the end; the objects' largest differences along the
    # way (a grasp or a release, where contact amplifies a small difference) are shown.
    placed_as_recorded = e_m[0] is None or (
        abs(e_m[1] - e_m[0]) <= PATH_TOLERANCE_M and abs(e_deg[1] - e_deg[0]) <= ANGLE_TOLERANCE_DEG
    )
    within = report.remote_path_rms_m <= PATH_TOLERANCE_M and placed_as_recorded
    lines = [
        f"episode {report.episode} ({report.task}, {report.method} mapping), "
        f"{report.frames} frames, replayed {report.sim_time_s:.2f} s simulated in "
        f"{report.wall_time_s:.1f} s",
        f"  remote end-effector path: RMS {1e3 * report.remote_path_rms_m:.3f} mm, "
        f"largest {1e3 * report.remote_path_max_m:.3f} mm",
        f"  local end-effector path:  RMS {1e3 * report.local_path_rms_m:.3f} mm",
    ]
    for name, err in report.object_position_error_m.items():
        lines.append(
            f"  remote {name}: largest difference {1e3 * err:.3f} mm, "
            f"{report.object_angle_error_deg[name]:.3f} deg"
        )
    lines.append(
        f"  placement error: recorded {placed(e_m, e_deg, 0)}, replayed {placed(e_m, e_deg, 1)}"
    )
    lines.append(
        f"  success: recorded {report.recorded_success}, replayed {report.replayed_success}; "
        f"path within {1e3 * PATH_TOLERANCE_M:g} mm RMS, placement within "
        f"{1e3 * PATH_TOLERANCE_M:g} mm and {ANGLE_TOLERANCE_DEG:g} deg of the recorded: "
        f"{'yes' if within else 'no'}"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    check_lerobot()
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}")
    pick = open_pick_metadata(args.dataset, args.episode)
    if pick is not None:
        report = replay_pick_episode(args.dataset, args.episode, pick, meshcat=meshcat)
        text = format_pick_report(report)
    else:
        report = replay_episode(args.dataset, args.episode, meshcat=meshcat)
        text = format_report(report)
    print(json.dumps(dataclasses.asdict(report), indent=2) if args.json else text)
    return 0
