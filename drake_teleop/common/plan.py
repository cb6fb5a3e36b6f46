"""Plans with limits: what a command would do, estimated from its inputs before any work.

A command states its work as :class:`Plan` items (simulated seconds of trials, points of a
fit, timed calls): :func:`check_plan` refuses one past its limit with an
:class:`~drake_teleop.common.errors.InputError` (one line: the estimate, the limit, why,
and ``--no-limits``, the one option of every command that lifts them), before anything
is built, allocated or written; :func:`announce` prints a long one's plan (how much, about
how long) before it starts. The limits are generous on purpose, far past any run of the
paper or the shipped studies; the manual's Commands page lists them with their reasons.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

from drake_teleop.common.errors import InputError

__all__ = ["LONG_RUN_S", "NO_LIMITS", "Plan", "announce", "check_plan", "human_duration"]

#: The option that lifts every limit (each command with a plan has it).
NO_LIMITS = "--no-limits"

#: A run estimated to take at least this long (wall seconds) prints its plan first.
LONG_RUN_S = 60.0


@dataclass(frozen=True)
class Plan:
    """One estimated quantity of a command's work and its limit.

    Attributes:
        what: the inputs it comes from, as the user gave them
            (``"--trials 1000 x 3 methods x 4 valves = 3000 trials"``).
        amount: the estimate, in ``unit``.
        unit: ``"simulated s"``, ``"points"``...
        limit: the most a run may plan without ``--no-limits``.
        why: why the limit is where it is (a few words: the time or memory it stands for).
        wall_s: the estimated wall-clock time, if known.
        rate: how ``wall_s`` was estimated (``"at ~1 wall s per simulated s"``).
    """

    what: str
    amount: float
    unit: str
    limit: float
    why: str
    wall_s: float | None = None
    rate: str = ""

    def estimate(self) -> str:
        """``"about 4.2e+06 simulated s (about 49 days at ~1 wall s per simulated s)"``."""
        text = f"about {_number(self.amount)} {self.unit}"
        if self.wall_s is not None:
            text += f" (about {human_duration(self.wall_s)}{' ' + self.rate if self.rate else ''})"
        return text


def _number(x: float) -> str:
    return f"{x:,.0f}" if abs(x) < 1e7 else f"{x:.3g}"


def human_duration(seconds: float) -> str:
    """``"45 s"``, ``"12 min"``, ``"3.4 h"``, ``"5.2 days"``, ``"3.1e+04 years"``."""
    if not math.isfinite(seconds):
        return "forever"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    days = seconds / 86400
    if days < 730:
        return f"{days:.1f} days"
    return f"{days / 365.25:.3g} years"


def check_plan(plan: Plan, *, no_limits: bool = False) -> None:
    """Refuse ``plan`` past its limit, unless ``no_limits``.

    Raises:
        InputError: one line with the estimate, the limit, its reason and ``--no-limits``.
    """
    if no_limits or plan.amount <= plan.limit:
        return
    raise InputError(
        f"{plan.what} is {plan.estimate()}, past the limit of {_number(plan.limit)} "
        f"{plan.unit} ({plan.why}); pass {NO_LIMITS} to run it anyway"
    )


def announce(plan: Plan, *, file=None) -> bool:
    """Print ``plan`` (``plan: ...``) if it is estimated to take :data:`LONG_RUN_S` or more;
    returns whether it printed. On stdout by default, where the commands' progress lines go.
    """
    if plan.wall_s is None or plan.wall_s < LONG_RUN_S:
        return False
    print(f"plan: {plan.what}, {plan.estimate()}", file=file or sys.stdout, flush=True)
    return True
