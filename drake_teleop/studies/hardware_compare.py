"""The bilateral demo with one side behind the in-process fake driver against the
all-simulated run of the same script: how far the LCM path moves the hands, and its cost.

``python -m drake_teleop.studies.hardware_compare [--duration 6] [--side local|remote|both]``
prints the end-effector path differences (RMS and max, both sides) and the wall and CPU
times of each run; ``--side-alone`` times the local LCM side without a simulated local
robot (the figures in BENCHMARKS.md).
"""

import argparse
import time

import numpy as np

from drake_teleop.mappings import DirectMapping
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.demo import demo_script
from drake_teleop.teleop.handles import logs_to_dict


def run_demo(duration: float, lcm_side: str | None) -> tuple[dict, float, float]:
    """The demo script for ``duration`` s, ``lcm_side`` behind a fake driver (or none);
    returns ``(logs, wall_s, cpu_s)``."""
    from pydrake.lcm import DrakeLcm

    config = BilateralTeleopConfig()
    kwargs = {}
    if lcm_side is not None:
        getattr(config, lcm_side).interface.kind = "lcm"
        config.fake_drivers = [lcm_side]
        kwargs = {"lcm": {lcm_side: DrakeLcm("memq://")}}
    handles = MakeBilateralTeleopDiagram(
        config, DirectMapping.identity(3), script=demo_script(config), **kwargs
    )
    sim = handles.create_simulator()
    wall, cpu = time.perf_counter(), time.process_time()
    sim.AdvanceTo(duration)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    handles.check_interfaces(sim.get_context())
    return logs_to_dict(handles, sim.get_context()), wall, cpu


def time_lcm_side_alone(duration: float) -> float:
    """CPU seconds of ``AdvanceTo`` for ``duration`` s of the demo with the local side over
    LCM and no local plant: a still robot's status (at ``q0``) published every 1 ms here,
    as a driver elsewhere would (its cost, about 30 us a message, is not counted)."""
    from drake import lcmt_panda_status
    from pydrake.lcm import DrakeLcm

    config = BilateralTeleopConfig()
    config.local.interface.kind = "lcm"
    lcm = DrakeLcm("memq://")
    handles = MakeBilateralTeleopDiagram(
        config, DirectMapping.identity(3), script=demo_script(config), lcm={"local": lcm}
    )
    sim = handles.create_simulator()
    msg = lcmt_panda_status()
    msg.num_joints = 7
    msg.joint_position = list(config.local.initial_q())
    for name in (
        "joint_position_desired",
        "joint_velocity",
        "joint_velocity_desired",
        "joint_acceleration_desired",
        "joint_torque",
        "joint_torque_desired",
        "joint_torque_external",
    ):
        setattr(msg, name, [0.0] * 7)
    cpu = 0.0
    for k in range(int(round(duration * 1e3))):
        msg.utime = 1000 * (k + 1)
        lcm.Publish(config.local.interface.status_channel, msg.encode())
        t0 = time.process_time()
        sim.AdvanceTo((k + 1) * 1e-3)
        cpu += time.process_time() - t0
    handles.check_interfaces(sim.get_context())
    return cpu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0, help="simulated s (default 6)")
    parser.add_argument("--side", choices=("local", "remote", "both"), default="both")
    parser.add_argument(
        "--side-alone",
        action="store_true",
        help="instead: the CPU time of the local LCM side alone (no local plant)",
    )
    args = parser.parse_args(argv)
    if args.side_alone:
        cpu = time_lcm_side_alone(args.duration)
        print(
            f"local side over LCM, no local plant: {cpu:.2f} s CPU for {args.duration:g} s "
            f"(CPU-time real-time factor {args.duration / cpu:.2f})"
        )
        return 0
    sides = ("local", "remote") if args.side == "both" else (args.side,)
    runs = {None: run_demo(args.duration, None)}
    for side in sides:
        runs[side] = run_demo(args.duration, side)
    ref = runs[None][0]
    for side in sides:
        for ee in ("local", "remote"):
            d = ref[f"{ee}_ee_pose"][:, :3] - runs[side][0][f"{ee}_ee_pose"][:, :3]
            d = np.linalg.norm(d, axis=1)
            print(
                f"{side} over LCM: {ee} end effector vs all-simulated: RMS "
                f"{1e3 * np.sqrt(np.mean(d**2)):.2f} mm, max {1e3 * d.max():.2f} mm"
            )
    length = np.linalg.norm(np.diff(ref["local_ee_pose"][:, :3], axis=0), axis=1).sum()
    print(f"local hand path length {length:.3f} m in {args.duration:g} s")
    for side, (_, wall, cpu) in runs.items():
        name = "all simulated" if side is None else f"{side} over LCM (fake driver)"
        print(
            f"{name}: {wall:.1f} s wall, {cpu:.1f} s CPU "
            f"(real-time factor {args.duration / wall:.2f} wall, {args.duration / cpu:.2f} CPU)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
