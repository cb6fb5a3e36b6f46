"""argparse ``type=`` checkers: a bad value is rejected while parsing, naming the option."""

from __future__ import annotations

import argparse
import math


def _number(kind, text: str):
    try:
        v = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not {'an integer' if kind is int else 'a number'}"
        ) from None
    if isinstance(v, float) and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def positive_int(text: str) -> int:
    """An integer >= 1."""
    v = _number(int, text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    v = _number(int, text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = _number(float, text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v:g}")
    return v


def add_no_limits_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-limits``: run a plan past the command's limits (:mod:`drake_teleop.common.plan`)."""
    parser.add_argument(
        "--no-limits",
        action="store_true",
        help="run even if the plan (trials, simulated seconds, points) is past this "
        "command's limits, which refuse runs nobody means (see the manual's Commands page)",
    )
