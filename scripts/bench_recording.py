"""What recording a valve run as a LeRobot dataset costs (BENCHMARKS.md, "LeRobot dataset
recording").

    python scripts/bench_recording.py trials [--pairs 3]   # valve trials, alternating
    python scripts/bench_recording.py episodes [--episodes 50] [--cameras 0]

``trials`` runs ``drake-teleop valve --method direct --trials 1 --valves 1 --no-plots``
alternately without and with ``--record`` (then with ``--cameras scene`` and ``all``
once each) and prints each run's trial wall and CPU time, the whole run's wall time and
the frame count. ``episodes`` writes synthetic episodes of a valve trial's length (473
frames of the valve features, and ``--cameras`` 320 x 240 videos) through the recording's
writer and prints the time to add and to save each, to see whether the 50th costs what
the first does.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _valve(out: Path, *extra) -> dict:
    cmd = [sys.executable, "-m", "drake_teleop.cli", "valve", "--method", "direct"]
    cmd += ["--trials", "1", "--valves", "1", "--no-plots", "--out", str(out), "--force"]
    t0 = time.perf_counter()
    subprocess.run(
        [*cmd, *extra], check=True, capture_output=True, env={**os.environ, "OMP_NUM_THREADS": "1"}
    )
    wall = time.perf_counter() - t0
    s = json.loads((out / "summary.json").read_text())
    m = s["trial_metrics"]["direct"][0]
    frames = None
    info = out / "dataset" / "meta" / "info.json"
    if info.is_file():
        frames = json.loads(info.read_text())["total_frames"]
    return {
        "args": " ".join(extra) or "(none)",
        "trial_wall_s": m["wall_time_s"],
        "trial_cpu_s": m["cpu_time_s"],
        "run_wall_s": s["total_wall_s"],
        "process_wall_s": wall,
        "sim_s": m["sim_time_s"] + 0.5,
        "frames": frames,
        "load": os.getloadavg()[0],
    }


def trials(args) -> None:
    tmp = Path(tempfile.mkdtemp())
    rows = []
    for i in range(args.pairs):
        for extra in ((), ("--record",)):
            rows.append(_valve(tmp / f"run{i}{len(extra)}", *extra))
            print(json.dumps(rows[-1]), flush=True)
    for cameras in ("scene", "all"):
        rows.append(_valve(tmp / f"cam_{cameras}", "--record", "--cameras", cameras))
        print(json.dumps(rows[-1]), flush=True)
    for key in ("trial_wall_s", "trial_cpu_s", "run_wall_s"):
        a = np.array([r[key] for r in rows[: 2 * args.pairs : 2]])
        b = np.array([r[key] for r in rows[1 : 2 * args.pairs : 2]])
        print(
            f"{key}: without {np.median(a):.2f}, with --record {np.median(b):.2f} "
            f"(median ratio of pairs {np.median(b / a):.3f})"
        )


def episodes(args) -> None:
    from drake_teleop.recording.dataset import EpisodeWriter, open_dataset
    from drake_teleop.robots import load_robot
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve.episodes.record import expected_features
    from drake_teleop.tasks.valve.experiment_config import ValveExperimentConfig

    config = ValveExperimentConfig()
    config.record.cameras = {0: "none", 2: "scene", 3: "all"}[args.cameras]
    robots = {side: load_robot("panda") for side in ("local", "remote")}
    features = expected_features(config, valve_scene.load_scene("default"), robots)
    root = Path(tempfile.mkdtemp()) / "ds"
    writer = EpisodeWriter(
        open_dataset(root, features, 30, robot_type="panda/panda", option="bench")
    )
    rng = np.random.default_rng(0)
    for k in range(args.episodes):
        writer.start("bench")
        t0 = time.perf_counter()
        for i in range(473):
            frame = {}
            for key, ft in features.items():
                if ft["dtype"] == "video":
                    frame[key] = rng.integers(0, 255, ft["shape"], dtype=np.uint8)
                else:
                    frame[key] = rng.standard_normal(ft["shape"]).astype(np.float32)
            writer.add(i / 30, frame)
        t1 = time.perf_counter()
        writer.save({"success": True})
        t2 = time.perf_counter()
        print(
            f"episode {k}: add {1e3 * (t1 - t0) / 473:.3f} ms/frame, save {t2 - t1:.3f} s",
            flush=True,
        )
    writer.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    t = sub.add_parser("trials")
    t.add_argument("--pairs", type=int, default=3)
    e = sub.add_parser("episodes")
    e.add_argument("--episodes", type=int, default=50)
    e.add_argument("--cameras", type=int, default=0, choices=[0, 2, 3])
    args = ap.parse_args()
    {"trials": trials, "episodes": episodes}[args.what](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
