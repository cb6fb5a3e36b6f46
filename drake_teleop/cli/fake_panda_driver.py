"""``drake-teleop fake-panda-driver``: a simulated Panda answering Drake's Franka driver
messages over LCM, to rehearse ``--local lcm`` / ``--remote lcm`` without a robot."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from drake_teleop.cli.options.values import positive_float
from drake_teleop.common import interrupt
from drake_teleop.common.config_io import load_typed
from drake_teleop.common.errors import EXIT_INTERRUPTED, EXIT_OK, ConfigError, InputError
from drake_teleop.hardware.interface_config import FakeDriverConfig
from drake_teleop.hardware.lcm_url import open_lcm
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.sides import make_fake_driver_diagram


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--lcm-url", default="", help="LCM URL to serve on (default: LCM's default URL)"
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="a BilateralTeleopConfig YAML: the world, start posture and channels of --side",
    )
    parser.add_argument(
        "--side",
        choices=("local", "remote"),
        default="local",
        help="which side of --config to simulate (default: local)",
    )
    parser.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        help="simulated seconds, paced to real time (default: until Ctrl-C)",
    )
    parser.add_argument(
        "--expire-sec",
        type=positive_float,
        default=0.1,
        help="drop commands older than this, as the driver's --expire_sec (default: 0.1)",
    )
    parser.add_argument("--meshcat", action="store_true", help="draw the simulated world")


def run(args: argparse.Namespace) -> int:
    import math

    config = BilateralTeleopConfig()
    if args.config is not None:
        config = load_typed(BilateralTeleopConfig, args.config, what="bilateral config")
        try:
            config.validate()
        except ValueError as e:
            raise ConfigError(f"{args.config}: {e}") from None
    fake = FakeDriverConfig(expire_sec=args.expire_sec)
    try:
        fake.validate()
    except ValueError as e:
        raise InputError(f"--expire-sec: {e}") from None
    duration = math.inf if args.duration is None else args.duration
    try:  # before anything is built: LCM itself only prints why it cannot open a URL
        lcm = open_lcm(args.lcm_url)
    except ValueError as e:
        raise InputError(f"--lcm-url: {e}") from None
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    diagram, arm, _lcm = make_fake_driver_diagram(
        config, args.side, lcm_url=args.lcm_url, fake=fake, meshcat=meshcat, lcm=lcm
    )
    from pydrake.systems.analysis import Simulator

    sim = Simulator(diagram)
    sim.set_target_realtime_rate(1.0)
    sim.Initialize()
    iface = getattr(config, args.side).interface
    print(
        f"fake Panda driver on {args.lcm_url or 'the default LCM URL'}: status on "
        f"{iface.status_channel} every {iface.period * 1e3:g} ms, torque commands on "
        f"{iface.command_channel}, hand on {iface.hand_command_channel or '(none)'}; "
        "Ctrl-C stops",
        flush=True,
    )
    wall0 = time.perf_counter()
    # A signal ends the current step (the monitor); the totals are printed either way.
    with interrupt.graceful_signals("fake-panda-driver"):
        sim.set_monitor(interrupt.simulator_monitor(diagram))
        while sim.get_context().get_time() < duration and not interrupt.requested():
            sim.AdvanceTo(min(sim.get_context().get_time() + 1.0, duration))
        counts = arm.counts(sim.get_context())
        stopped = f", stopped by {interrupt.reason()}" if interrupt.requested() else ""
        print(
            f"simulated {sim.get_context().get_time():.2f} s in "
            f"{time.perf_counter() - wall0:.2f} s; commands received {counts['received']}, "
            f"rejected {counts['rejected']}{stopped}",
            flush=True,
        )
        return EXIT_INTERRUPTED if interrupt.requested() else EXIT_OK
