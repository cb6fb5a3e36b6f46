"""``drake-teleop bilateral``: simulate the bilateral loop and report its real-time factor."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from drake_teleop.cli.options.link import (
    add_link_arguments,
    link_configs,
)
from drake_teleop.cli.options.output import fresh_run_dir
from drake_teleop.cli.options.robots import (
    add_robot_arguments,
    load_side_robots,
)
from drake_teleop.cli.options.values import add_no_limits_argument, positive_float
from drake_teleop.common import interrupt
from drake_teleop.common.config_io import load_typed
from drake_teleop.common.errors import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    ConfigError,
    InputError,
)
from drake_teleop.common.io import save_figure_atomic, write_json_atomic
from drake_teleop.common.manifest import Manifest
from drake_teleop.common.out_dir import check_out_dir, make_out_dir
from drake_teleop.common.plan import Plan, announce, check_plan
from drake_teleop.hardware.lcm_url import open_lcm
from drake_teleop.hardware.options import (
    add_interface_arguments,
    interfaces_from_args,
)
from drake_teleop.mappings import DirectMapping, MappingFileError, load_mapping
from drake_teleop.mappings import quaternion as quat
from drake_teleop.robots import solve_start_configuration
from drake_teleop.tasks.valve.run_options import check_reference_rate, parse_eval_latency
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.demo import demo_script
from drake_teleop.teleop.handles import RobotInterfaceError, logs_to_dict
from drake_teleop.world.world import ee_pose

EPILOG = (
    "exit status: 0 the run finished; 1 a robot over LCM stopped mid-run; 2 bad input (one "
    "line names the option, file or field; nothing ran) or a robot over LCM never started; "
    "130 interrupted by Ctrl-C or SIGTERM (summary.json says "
    '"complete": false and covers what was simulated; a second Ctrl-C exits at once)'
)

#: Wall seconds per simulated second of the demo loop: 10 simulated s took 3.5 s on the
#: 2-core development machine (real-time factor ~2.9; BENCHMARKS.md has 2.7-3.0).
WALL_S_PER_SIMULATED_S = 0.35
#: The loop's logs, kept in memory until the run ends: ~0.7 MB per simulated second
#: (the peak RSS of 2 s and 12 s runs differed by 7 MB).
LOG_BYTES_PER_SIMULATED_S = 0.7e6
#: The longest --duration without --no-limits: an hour of the loop, ~2.5 GB of logs.
LIMIT_SIMULATED_S = 3600.0


def duration_plan(option: str, duration: float, *, wall_s_per_s: float, rate: str) -> Plan:
    """The plan of ``duration`` simulated seconds of the bilateral loop (its logs grow
    with it; :data:`LIMIT_SIMULATED_S`)."""
    return Plan(
        what=f"{option} {duration:g}",
        amount=duration,
        unit="simulated s",
        limit=LIMIT_SIMULATED_S,
        why=f"the logs kept in memory grow by ~{LOG_BYTES_PER_SIMULATED_S / 1e6:g} MB per "
        f"simulated s: ~{LIMIT_SIMULATED_S * LOG_BYTES_PER_SIMULATED_S / 1e9:.1f} GB at the limit",
        wall_s=duration * wall_s_per_s,
        rate=rate,
    )


_OUTPUTS = ("ee_trajectories.png", "operator_force.png", "summary.json", "manifest.json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--duration", type=positive_float, default=10.0, help="simulated seconds (default: 10)"
    )
    parser.add_argument(
        "--mapping",
        type=Path,
        default=None,
        help="a saved mapping file (.npz); default: the identity DirectMapping",
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="a BilateralTeleopConfig YAML file (default: built-in defaults)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder for the PNGs and summary.json (default: runs/bilateral-<time>)",
    )
    parser.add_argument("--force", action="store_true", help="overwrite existing outputs in --out")
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="show both worlds in Meshcat (slows the simulation down)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--reference-rate-hz",
        type=float,
        default=None,
        help="rate of the reference holds (default: the config's, 100 Hz; 1000 evaluates "
        "the mappings every control tick)",
    )
    parser.add_argument(
        "--eval-latency",
        default=None,
        help="none, measured or a latency in ms of each mapping evaluation "
        "(default: the config's, none)",
    )
    add_interface_arguments(parser)
    add_robot_arguments(parser, default=None)
    add_link_arguments(parser)
    add_no_limits_argument(parser)


def _out_dir(out: Path | None, force: bool, plots: bool) -> Path:
    out = check_out_dir(fresh_run_dir("bilateral") if out is None else out)
    names = _OUTPUTS if plots else _OUTPUTS[2:]
    existing = [n for n in names if (out / n).exists()]
    if existing and not force:
        raise InputError(
            f"{out} already has {', '.join(existing)}; pass --force to "
            "overwrite or choose another --out"
        )
    return make_out_dir(out)


def _plots(logs: dict, out: Path) -> None:
    # Deferred: matplotlib (with its Agg backend) loads only when a figure is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig = plt.figure(figsize=(11, 4.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    for side, color in (("local", "tab:blue"), ("remote", "tab:orange")):
        p = logs[f"{side}_ee_pose"][:, :3]
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], color=color, label=f"{side} end effector")
    if "operator_hand_target" in logs:
        h = logs["operator_hand_target"][:, :3]
        ax3.plot(h[:, 0], h[:, 1], h[:, 2], "k:", lw=0.8, label="operator hand target")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.legend(fontsize=8)
    ax = fig.add_subplot(1, 2, 2)
    t = logs["local_ee_pose_t"]
    for k, axis in enumerate("xyz"):
        ax.plot(t, logs["local_ee_pose"][:, k], color=f"C{k}", label=f"local {axis}")
        ax.plot(t, logs["remote_ee_pose"][:, k], "--", color=f"C{k}", label=f"remote {axis}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position (m)")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    save_figure_atomic(fig, out / "ee_trajectories.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    if "operator_wrench" in logs:
        w = logs["operator_wrench"]
        t = logs["operator_wrench_t"]
        ax.plot(t, np.linalg.norm(w[:, 3:], axis=1), label="|force| (N)")
        ax.plot(t, np.linalg.norm(w[:, :3], axis=1), label="|torque| (Nm)")
    ax.set_xlabel("time (s)")
    ax.set_title("operator interaction force on the local robot")
    ax.legend()
    fig.tight_layout()
    save_figure_atomic(fig, out / "operator_force.png", dpi=120)
    plt.close(fig)


def _load_inputs(args: argparse.Namespace):
    """The config and the mapping the options name (one-line errors, before any work)."""
    config = BilateralTeleopConfig()
    if args.config is not None:
        config = load_typed(BilateralTeleopConfig, args.config, what="bilateral config")
        try:
            config.validate()
        except ValueError as e:
            raise ConfigError(f"{args.config}: {e}") from None
    for side, robot in load_side_robots(args).items():
        side_config = getattr(config, side)
        if robot != side_config.robot:
            side_config.robot = robot
            side_config.q0 = []  # the new robot's home posture
    try:
        if args.reference_rate_hz is not None:
            config.reference_period = check_reference_rate(args.reference_rate_hz, config.time_step)
        if args.eval_latency is not None:
            config.reference_latency_s, config.reference_latency_measured = parse_eval_latency(
                args.eval_latency
            )
        robot_kwargs = interfaces_from_args(args).apply(config)
        channel, feedback = link_configs(args)
        if channel != config.channel or args.feedback != "auto":
            # The options override the YAML's link settings only when given.
            config.channel, config.feedback = channel, feedback
        config.validate()
        for side in ("local", "remote"):  # LCM only prints why it cannot open a URL
            iface = getattr(config, side).interface
            if iface.is_lcm and side not in config.fake_drivers:
                try:
                    open_lcm(iface.lcm_url)
                except ValueError as e:
                    raise ValueError(f"{side}.interface.lcm_url (--lcm-url): {e}") from None
    except ValueError as e:
        raise InputError(str(e)) from None
    if args.mapping is None:
        mapping = DirectMapping.identity(3)
    else:
        try:
            mapping = load_mapping(args.mapping)
        except FileNotFoundError:
            raise InputError(f"--mapping: no mapping file at {args.mapping}") from None
        except MappingFileError as e:
            raise InputError(f"--mapping: {e}") from None
        if mapping.dim != 3:
            raise InputError(
                f"--mapping: {args.mapping} is a {mapping.dim}D mapping; the bilateral loop "
                "needs 3D"
            )
    if not config.remote.interface.is_lcm:  # a real robot starts where it stands
        try:
            _start_remote_at_mapped_pose(config, mapping)
        except RuntimeError as e:
            raise InputError(f"remote robot: {e}") from None
    return config, mapping, robot_kwargs


def _start_remote_at_mapped_pose(config, mapping) -> None:
    """If the remote end effector at its ``q0`` is not where the mapping sends the local
    one's (robots that differ), start the remote arm at an IK solution that puts it there,
    so the run does not begin with a reference jump. (Two identical robots under the
    default identity mapping already agree, and keep their ``q0``.)"""
    import numpy as np
    from pydrake.math import RigidTransform, RotationMatrix

    X_L = ee_pose(config.local)
    p, q = mapping.forward(X_L.translation(), X_L.rotation().ToQuaternion().wxyz())
    X_target = RigidTransform(RotationMatrix(quat.to_matrix(q)), p)
    X_R = ee_pose(config.remote)
    angle = X_R.rotation().InvertAndCompose(X_target.rotation()).ToAngleAxis().angle()
    if np.linalg.norm(X_R.translation() - p) < 1e-3 and angle < 1e-2:
        return
    remote = config.remote
    config.remote.q0 = solve_start_configuration(
        remote.robot, X_target, X_WB=remote.base.transform(), q_guess=remote.initial_q()
    ).tolist()


def run(args: argparse.Namespace) -> int:
    plan = duration_plan(
        "--duration",
        args.duration,
        wall_s_per_s=WALL_S_PER_SIMULATED_S,
        rate=f"at ~{WALL_S_PER_SIMULATED_S:g} wall s per simulated s",
    )
    check_plan(plan, no_limits=args.no_limits)
    config, mapping, robot_kwargs = _load_inputs(args)
    out = _out_dir(args.out, args.force, not args.no_plots)
    announce(plan)
    # The handlers stay while the outputs are written: a second Ctrl-C exits at once.
    with interrupt.graceful_signals("bilateral"):
        return _simulate(args, config, mapping, robot_kwargs, out)


def _simulate(args, config, mapping, robot_kwargs, out: Path) -> int:
    from pydrake.common.yaml import yaml_dump_typed

    manifest = Manifest(out, "bilateral", args)
    manifest.record(config={"bilateral_yaml": yaml_dump_typed(config), "mapping": mapping.kind})
    # A run that raises leaves its manifest "crashed", not "running".
    with manifest.on_error():
        return _run_and_report(args, config, mapping, robot_kwargs, out, manifest)


def _run_and_report(args, config, mapping, robot_kwargs, out: Path, manifest) -> int:
    import numpy as np

    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    # Enough laps of the demo script to keep both robots moving for the whole run.
    lap_s = 5 * 1.2
    script = demo_script(config, cycles=max(1, int(np.ceil(args.duration / lap_s))))
    t0 = time.perf_counter()
    handles = MakeBilateralTeleopDiagram(
        config, mapping, script=script, meshcat=meshcat, **robot_kwargs
    )
    sim = handles.create_simulator()
    build_s = time.perf_counter() - t0
    if meshcat is not None:
        # Watched live, the run is paced to wall-clock time (the RTF is then at most 1).
        sim.set_target_realtime_rate(1.0)
    # The simulator's monitor ends AdvanceTo at the next step on a Ctrl-C; the summary and
    # plots then cover what ran.
    wall0, cpu0 = time.perf_counter(), time.process_time()
    sim.AdvanceTo(args.duration)
    stopped = interrupt.requested()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    try:
        handles.check_interfaces(sim.get_context())
    except RobotInterfaceError as e:
        manifest.finish("robot interface error")
        print(f"error: {e}", file=sys.stderr)
        return 2 if e.at_start else 1
    simulated = sim.get_context().get_time()
    logs = logs_to_dict(handles, sim.get_context())
    fwd_stats, bwd_stats = (
        m.eval_stats(m.GetMyContextFromRoot(sim.get_context()))
        for m in (handles.forward_mapping, handles.backward_mapping)
    )

    err = np.linalg.norm(logs["local_ee_pose"][:, :3] - logs["remote_ee_pose"][:, :3], axis=1)
    force = np.linalg.norm(logs["operator_wrench"][:, 3:], axis=1)
    speed = np.linalg.norm(logs["remote_ee_velocity"][:, 3:], axis=1)
    summary = {
        # False: a Ctrl-C / SIGTERM stopped the run at simulated_s < requested_s.
        "complete": not stopped,
        "robots": {"local": config.local.robot.name, "remote": config.remote.robot.name},
        "requested_s": args.duration,
        "simulated_s": simulated,
        "wall_s": wall,
        "cpu_s": cpu,
        "real_time_factor": simulated / wall,
        "real_time_factor_cpu": simulated / cpu,
        "build_s": build_s,
        "mapping": mapping.kind,
        "mapping_evaluations": fwd_stats.eval_count + bwd_stats.eval_count,
        "mapping_eval_ms": {
            "forward": fwd_stats.mean_eval_time_ms,
            "backward": bwd_stats.mean_eval_time_ms,
        },
        "local_remote_distance_m": {"mean": float(err.mean()), "max": float(err.max())},
        "operator_force_n": {
            "mean": float(force.mean()),
            "std": float(force.std()),
            "max": float(force.max()),
        },
        "peak_remote_speed_mps": float(speed.max()),
        "waypoints_done": int(logs["operator_waypoint"][-1, 0]),
        "interfaces": {s: getattr(config, s).interface.kind for s in ("local", "remote")},
        "lcm_status": handles.interface_counts(sim.get_context()),
        **(handles.link.stats(sim.get_context()) if handles.link.channels else {}),
    }
    write_json_atomic(out / "summary.json", summary)
    if not args.no_plots:
        _plots(logs, out)
    manifest.finish("interrupted" if stopped else "complete")
    print(
        f"simulated {simulated:g} s{' (interrupted)' if stopped else ''} in {wall:.2f} s "
        f"wall ({cpu:.2f} s CPU): "
        f"real-time factor {summary['real_time_factor']:.2f} "
        f"(CPU-time based {summary['real_time_factor_cpu']:.2f})"
    )
    print(
        f"mapping evaluations: {summary['mapping_evaluations']}, mean "
        f"{summary['mapping_eval_ms']['forward']:.3f} ms forward / "
        f"{summary['mapping_eval_ms']['backward']:.3f} ms backward"
    )
    print(
        f"local-remote end effector distance: mean {err.mean() * 1e3:.1f} mm, max "
        f"{err.max() * 1e3:.1f} mm; operator force mean {force.mean():.2f} N, "
        f"max {force.max():.2f} N"
    )
    print(f"wrote {out}")
    return EXIT_INTERRUPTED if stopped else EXIT_OK
