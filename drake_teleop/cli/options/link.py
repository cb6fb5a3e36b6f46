"""The network and feedback options shared by ``valve``, ``bilateral`` and ``reliability``."""

from __future__ import annotations

import argparse

from drake_teleop.link.link_config import (
    FEEDBACK_MODES,
    ChannelConfig,
    FeedbackConfig,
    OutageConfig,
)


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """``--delay-ms``, ``--jitter-ms``, ``--loss``, ``--burst``, ``--outage``, ``--feedback``."""
    g = parser.add_argument_group("network and feedback (default: ideal channel, auto feedback)")
    g.add_argument(
        "--delay-ms", type=float, default=0.0, help="one-way delay of every packet (default: 0)"
    )
    g.add_argument(
        "--jitter-ms",
        type=float,
        default=0.0,
        help="uniform extra delay 0..J ms per packet; reorders packets (default: 0)",
    )
    g.add_argument(
        "--loss", type=float, default=0.0, help="packet loss rate P in [0, 1) (default: 0)"
    )
    g.add_argument(
        "--burst",
        type=float,
        default=1.0,
        help="mean number of consecutive losses (Gilbert-Elliott); 1: independent (default)",
    )
    g.add_argument(
        "--outage",
        action="append",
        default=[],
        metavar="START_S:DURATION_S",
        help="a window in which every packet is lost; repeatable",
    )
    g.add_argument(
        "--feedback",
        default="auto",
        help="haptic feedback: auto (scaled down with the delay), full, none (default: auto)",
    )


def link_configs(args: argparse.Namespace):
    """``(ChannelConfig, FeedbackConfig)`` from the options.

    Raises:
        ValueError: a bad option value, with a one-line message naming the option.
    """
    outages = []
    for text in args.outage:
        try:
            start, duration = (float(x) for x in text.split(":"))
        except ValueError:
            raise ValueError(f"--outage must be START_S:DURATION_S, got {text!r}") from None
        outages.append(OutageConfig(start_s=start, duration_s=duration))
    if args.feedback not in FEEDBACK_MODES:
        raise ValueError(
            f"--feedback must be one of {', '.join(FEEDBACK_MODES)}, got {args.feedback!r}"
        )
    import math

    for option, v in (("--delay-ms", args.delay_ms), ("--jitter-ms", args.jitter_ms)):
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"{option} must be a finite number >= 0, got {v!r}")
    if not math.isfinite(args.loss) or not 0.0 <= args.loss < 1.0:
        raise ValueError(f"--loss must be in [0, 1), got {args.loss!r}")
    if not math.isfinite(args.burst) or args.burst < 1.0:
        raise ValueError(f"--burst must be >= 1, got {args.burst!r}")
    for o, text in zip(outages, args.outage, strict=True):
        if (
            not (math.isfinite(o.start_s) and math.isfinite(o.duration_s))
            or min(o.start_s, o.duration_s) < 0
        ):
            raise ValueError(f"--outage needs START_S, DURATION_S >= 0, got {text!r}")
    channel = ChannelConfig(
        delay_s=args.delay_ms * 1e-3,
        jitter_s=args.jitter_ms * 1e-3,
        loss=args.loss,
        burst_length=args.burst,
        outages=outages,
    )
    try:
        channel.validate()  # e.g. a loss rate too high for its bursts
    except ValueError as e:
        raise ValueError(f"--loss/--burst: {e}") from None
    return channel, FeedbackConfig(mode=args.feedback)
