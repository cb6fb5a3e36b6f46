"""``drake-teleop bench``: the iterative mapping on the 2D toy scene against the paper's
Table I (training time to tolerance and single-pose evaluation times).

Also runs as ``python -m drake_teleop.cli.bench``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from drake_teleop.cli.main import main as cli_main
from drake_teleop.cli.options.values import add_no_limits_argument, positive_int
from drake_teleop.common.machine import cpu_model
from drake_teleop.common.plan import Plan, announce, check_plan
from drake_teleop.mappings import IterativeMapping
from drake_teleop.mappings import quaternion as quat
from drake_teleop.tasks.toy2d.scene import toy_poses
from drake_teleop.tasks.toy2d.table import toy_plans

#: The paper's Table I, iterative column, keyed by N_s: train s, forward/backward/velocity ms.
PAPER_ITERATIVE = {
    1: (0.051, 0.44, 1.2, 5.1),
    10: (0.61, 4.4, 9.7, 45.0),
    100: (9.5, 28.0, 68.0, 320.0),
}
#: The speeds the iterative mapping is to reach on the 2-core development machine, at
#: most (same units): printed beside the measured times.
TARGETS = {1: (0.05, 0.05, 0.1, 0.1), 100: (2.0, 0.5, 1.0, 1.0)}


EPILOG = "exit status: 0 done; 2 bad input (one line names the option)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--ns",
        type=positive_int,
        nargs="+",
        default=[1, 10, 100],
        help="points per object N_s (default: 1 10 100)",
    )
    parser.add_argument(
        "--repeats",
        type=positive_int,
        default=2000,
        help="timed single-pose calls per method; the median is reported (default: 2000)",
    )
    parser.add_argument(
        "--train-repeats",
        type=positive_int,
        default=5,
        help="fits per N_s; the median wall time of the whole fit call is reported (default: 5)",
    )
    parser.add_argument("--markdown", action="store_true", help="also print the table as Markdown")
    add_no_limits_argument(parser)


#: The most fits per N_s without --no-limits (the median of 5 is the default).
MAX_TRAIN_REPEATS = 1000


def check_bench_plan(args: argparse.Namespace) -> Plan:
    """Refuse a bench past its limits (points, timed calls, fits per N_s) before any work;
    returns its whole plan."""
    checks, plan = toy_plans(
        args.ns,
        ["iterative"],
        args.repeats,
        fits_per_ns=args.train_repeats,
        kinds=4,
        fits_option=f" x --train-repeats {args.train_repeats}",
    )
    checks.append(
        Plan(
            what=f"--train-repeats {args.train_repeats}",
            amount=args.train_repeats,
            unit="fits per N_s",
            limit=MAX_TRAIN_REPEATS,
            why="200 times the default; the median of 1,000 fits is as steady as it gets",
        )
    )
    for check in checks:
        check_plan(check, no_limits=args.no_limits)
    return plan


def _median_call_ms(fn, args_list, repeats: int) -> float:
    """Median wall time of one call, cycling through ``args_list``."""
    n = len(args_list)
    for k in range(min(50, repeats)):  # warm caches and branch predictors
        fn(*args_list[k % n])
    times = []
    clock = time.perf_counter_ns
    for k in range(repeats):
        a = args_list[k % n]
        t0 = clock()
        fn(*a)
        times.append(clock() - t0)
    return statistics.median(times) * 1e-6


def _query_poses(local, n: int, seed: int):
    """Single poses near the objects and across the workspace, where the kernels act."""
    import numpy as np

    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(local), n)
    p = local.positions[idx] + rng.normal(scale=0.05, size=(n, 2))
    q = quat.from_yaw(rng.uniform(-np.pi, np.pi, n))
    v = rng.normal(scale=0.1, size=(n, 2))
    w = np.zeros((n, 3))
    w[:, 2] = rng.normal(scale=0.5, size=n)
    return p, q, v, w


def bench_iterative(ns_list, repeats: int, train_repeats: int, out=None) -> list[dict]:
    """Fit and time the iterative mapping for each ``N_s``; returns one row per ``N_s``."""
    import warnings

    out = sys.stdout if out is None else out
    # Numba compiles (or loads its on-disk cache) on the first call of each function: time
    # that once here so that it is not counted in the figures below.
    t0 = time.perf_counter()
    local, remote, _ = toy_poses(1)
    m = IterativeMapping.fit(local, remote)
    t_fit = time.perf_counter() - t0
    p, q, v, w = _query_poses(local, 1, 0)
    t0 = time.perf_counter()
    p2, q2 = m.forward(p[0], q[0])
    m.backward(p2, q2)
    m.jacobian(p[0])
    m.forward_velocity(p[0], q[0], v[0], w[0])
    m.backward_velocity(p2, q2, v[0], w[0])
    t_eval = time.perf_counter() - t0
    print(
        f"first calls (numba compile or cache load, not counted below): fit {t_fit:.2f} s, "
        f"evaluation {t_eval:.2f} s",
        file=out,
    )

    rows = []
    for ns in ns_list:
        local, remote, _ = toy_poses(ns)
        times = []
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for _ in range(train_repeats):
                t0 = time.perf_counter()
                m = IterativeMapping.fit(local, remote)
                times.append(time.perf_counter() - t0)
        for w_ in caught:
            print(f"warning: {w_.message}", file=out)
        r = m.fit_report
        p, q, v, w = _query_poses(local, 200, ns)
        P2, Q2 = m.forward(p, q)
        single = [(p[i], q[i]) for i in range(len(p))]
        single2 = [(P2[i], Q2[i]) for i in range(len(p))]
        single_v = [(p[i], q[i], v[i], w[i]) for i in range(len(p))]
        single_v2 = [(P2[i], Q2[i], v[i], w[i]) for i in range(len(p))]
        rows.append(
            {
                "ns": ns,
                "points": len(local),
                "train_s": statistics.median(times),
                "kernels": r.kernels,
                "translations": r.extra.get("translations"),
                "rotations": r.extra.get("rotations"),
                "position_error_m": r.position_error_m,
                "orientation_error_rad": r.orientation_error_rad,
                "converged": r.converged,
                "forward_ms": _median_call_ms(m.forward, single, repeats),
                "backward_ms": _median_call_ms(m.backward, single2, repeats),
                "velocity_ms": _median_call_ms(m.forward_velocity, single_v, repeats),
                "backward_velocity_ms": _median_call_ms(m.backward_velocity, single_v2, repeats),
            }
        )
    return rows


def _paper(ns: int, k: int) -> str:
    v = PAPER_ITERATIVE.get(ns)
    return "-" if v is None else f"{v[k]:g}"


def _target(ns: int, k: int) -> str:
    v = TARGETS.get(ns)
    return "" if v is None else f" (target <= {v[k]:g})"


def format_table(rows: list[dict], markdown: bool = False) -> str:
    head = [
        "N_s",
        "points",
        "train s [paper]",
        "kernels (T/R)",
        "mean pos err m",
        "mean angle err rad",
        "converged",
        "forward ms [paper]",
        "backward ms [paper]",
        "velocity ms [paper]",
        "backward velocity ms",
    ]
    body = []
    for r in rows:
        ns = r["ns"]
        body.append(
            [
                str(ns),
                str(r["points"]),
                f"{r['train_s']:.4f} [{_paper(ns, 0)}]",
                f"{r['kernels']} ({r['translations']}/{r['rotations']})",
                f"{r['position_error_m']:.2e}",
                f"{r['orientation_error_rad']:.4f}",
                "yes" if r["converged"] else "NO",
                f"{r['forward_ms']:.4f} [{_paper(ns, 1)}]",
                f"{r['backward_ms']:.4f} [{_paper(ns, 2)}]",
                f"{r['velocity_ms']:.4f} [{_paper(ns, 3)}]",
                f"{r['backward_velocity_ms']:.4f}",
            ]
        )
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(b) + " |" for b in body]
        return "\n".join(lines)
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return "\n".join([fmt.format(*head)] + [fmt.format(*b) for b in body])


def _targets_met(rows: list[dict]) -> list[str]:
    lines = []
    for r in rows:
        t = TARGETS.get(r["ns"])
        if t is None:
            continue
        got = (r["train_s"], r["forward_ms"], r["backward_ms"], r["velocity_ms"])
        names = ("train", "forward", "backward", "velocity")
        misses = [
            f"{n} {g:.4g} > {lim:g}" for n, g, lim in zip(names, got, t, strict=True) if g > lim
        ]
        lines.append(
            f"N_s={r['ns']}: "
            + ("all targets met" if not misses else "MISSED " + ", ".join(misses))
        )
    return lines


def run(args: argparse.Namespace) -> int:
    # --ns, --repeats, --train-repeats >= 1: checked while parsing (positive_int); their
    # sizes here, before any work.
    plan = check_bench_plan(args)
    announce(plan)
    load = os.getloadavg()
    print(
        f"machine: {cpu_model()}, {os.cpu_count()} CPUs, "
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    rows = bench_iterative(args.ns, args.repeats, args.train_repeats)
    print(
        "\nIterative mapping, 2D toy scene (5 objects x N_s points); times are medians; "
        "[paper's Table I, i7-7700HQ]"
    )
    print(format_table(rows))
    for line in _targets_met(rows):
        print(line)
    if args.markdown:
        print()
        print(format_table(rows, markdown=True))
    load = os.getloadavg()
    print(f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0 if all(r["converged"] for r in rows) else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m drake_teleop.cli.bench ...``: the same as ``drake-teleop bench ...``
    (bad options are one line and exit status 2)."""
    return cli_main(["bench", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
