"""Input latency of ``drake-teleop interactive``: from a slider change in the page to the
remote reference moving, in wall-clock time, measured in headless Chromium.

Run ``python -m drake_teleop.interactive.bench [--moves N] [--fps F] [--out DIR]``. It
starts the command, opens the page, and N times presses the x slider, waits for the robot
to settle, then drags the knob 3 cm (alternately +x and -x) in one mouse move. For each
move, the page's send time (recorded in the page) is compared with the wall-clock time at
which the simulation's remote reference hold first moved 0.1 mm the way the mapping's
Jacobian predicts (recorded by the session's simulator monitor; both clocks are the same
machine's). Prints one line per move and the median and maximum; writes
``latency.json`` into the session's output folder.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from drake_teleop.interactive import page
from drake_teleop.interactive.logs import reference_response, sim_time_of
from drake_teleop.mappings import load_mapping

X_SLIDER, TIME_READOUT = "hand x (m)", "sim time (s)"


def wait_sim_time(driver, t: float, proc, timeout: float = 300.0) -> float:
    """Waits until the page's simulated-time readout reaches ``t``; returns it."""
    deadline = time.monotonic() + timeout
    while (now := page.value(driver, TIME_READOUT)) < t:
        page.check_not_reloaded(driver)
        if proc.poll() is not None:
            raise RuntimeError("the interactive command ended early")
        if time.monotonic() > deadline:
            raise TimeoutError(f"simulated time stuck at {now} s")
        time.sleep(0.05)
    return now


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=6, help="slider moves (default: 6)")
    parser.add_argument("--fps", type=float, default=25.0, help="page frames/s (default: 25)")
    parser.add_argument("--method", default="iterative", choices=["iterative", "nn", "direct"])
    parser.add_argument("--out", type=Path, required=True, help="the session's output folder")
    args = parser.parse_args(argv)

    cmd = [sys.executable, "-m", "drake_teleop.cli", "interactive", "--method", args.method]
    cmd += ["--port", "0", "--fps", str(args.fps), "--duration", "600", "--out", str(args.out)]
    err = open(Path(args.out).parent / f"{Path(args.out).name}.stderr.txt", "w")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True)
    driver = None
    moves = []
    try:
        url = None
        for line in proc.stdout:
            if m := re.search(r"Meshcat: (http://\S+)", line):
                url = m.group(1)
            if line.startswith("waiting for a browser"):
                break
        if url is None:
            raise RuntimeError("the command printed no Meshcat URL")
        driver = page.chromium(width=1000, height=600)
        page.open_page(driver, url, control=TIME_READOUT)
        page.throttle_rendering(driver)
        page.record_changes(driver, X_SLIDER)
        t = wait_sim_time(driver, 1.0, proc)
        for k in range(args.moves):
            grip = page.press(driver, X_SLIDER)
            t = wait_sim_time(driver, t + 1.5, proc)
            pressed = page.value(driver, X_SLIDER)
            sign = 1.0 if k % 2 == 0 else -1.0
            n_before = len(page.changes(driver, X_SLIDER))
            page.drag_to(driver, X_SLIDER, pressed + sign * 0.03, grip)
            t = wait_sim_time(driver, t + 0.5, proc)
            sent = page.changes(driver, X_SLIDER)[n_before:]
            moved = [(tw, v) for tw, v in sent if abs(v - pressed) > 0.02]
            if moved:
                moves.append((moved[0][0], sign))
        page.click_button(driver, "Stop")
        proc.wait(timeout=600)
    finally:
        if driver is not None:
            driver.quit()
        if proc.poll() is None:
            proc.kill()
        err.close()
    if proc.returncode != 0:
        print(f"the interactive command failed ({proc.returncode})", file=sys.stderr)
        return 1
    logs = dict(np.load(Path(args.out) / "logs" / f"interactive_{args.method}.npz"))
    mapping = load_mapping(Path(args.out) / f"mapping_{args.method}.npz")
    summary = json.loads((Path(args.out) / "summary.json").read_text())
    rows = []
    for t_wall, sign in moves:
        t_sim = sim_time_of(logs, t_wall)
        k = np.searchsorted(logs["local_ee_pose_t"], t_sim)
        p_local = logs["local_ee_pose"][min(k, len(logs["local_ee_pose"]) - 1), :3]
        direction = mapping.jacobian(p_local) @ np.array([sign, 0.0, 0.0])
        response = reference_response(logs, t_wall, direction)
        if response is None:
            rows.append({"t_sim_s": t_sim, "latency_ms": None})
            continue
        rows.append(
            {
                "t_sim_s": t_sim,
                "latency_ms": 1e3 * (response[0] - t_wall),
                "sim_latency_ms": 1e3 * (response[1] - t_sim),
            }
        )
    lat = np.array([r["latency_ms"] for r in rows if r["latency_ms"] is not None])
    for r in rows:
        print(json.dumps(r))
    result = {
        "moves": rows,
        "median_ms": float(np.median(lat)) if len(lat) else None,
        "max_ms": float(lat.max()) if len(lat) else None,
        "real_time_factor": summary["duration"]["real_time_factor"],
        "fps": args.fps,
    }
    (Path(args.out) / "latency.json").write_text(json.dumps(result, indent=2))
    print(
        f"latency over {len(lat)} moves: median {result['median_ms']:.1f} ms, max "
        f"{result['max_ms']:.1f} ms (real-time factor {result['real_time_factor']:.2f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
