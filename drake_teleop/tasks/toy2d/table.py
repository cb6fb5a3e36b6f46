"""The paper's Table I on the 2D toy scene: fit both learned mappings, time them, compare.

Shared by ``drake-teleop toy2d`` and ``notebooks/toy_2d.ipynb``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from drake_teleop.common.plan import Plan
from drake_teleop.mappings.base import Mapping
from drake_teleop.mappings.flow.mapping import FlowMapping
from drake_teleop.mappings.iterative.mapping import IterativeMapping
from drake_teleop.tasks.toy2d.scene import toy_poses

#: Table I of Gao et al. 2021 (i7-7700HQ laptop): per N_s, per method, seconds / ms.
PAPER_TABLE_I = {
    "iterative": {
        1: {"train_s": 0.051, "forward_ms": 0.44, "backward_ms": 1.2, "velocity_ms": 5.1},
        10: {"train_s": 0.61, "forward_ms": 4.4, "backward_ms": 9.7, "velocity_ms": 45.0},
        100: {"train_s": 9.5, "forward_ms": 28.0, "backward_ms": 68.0, "velocity_ms": 320.0},
    },
    "nn": {
        1: {"train_s": 1.5e3, "forward_ms": 0.54, "backward_ms": 0.55, "velocity_ms": 1.01},
        10: {"train_s": 2.5e3, "forward_ms": 0.58, "backward_ms": 0.56, "velocity_ms": 1.09},
        100: {"train_s": 4.6e3, "forward_ms": 0.59, "backward_ms": 0.58, "velocity_ms": 1.04},
    },
}

BATCH_KEYS = ("forward_per_s", "backward_per_s", "velocity_per_s")

METHOD_LABELS = {"iterative": "Iterative", "nn": "NN (Real NVP)"}

#: Points of the toy scene per N_s (five objects).
POINTS_PER_NS = 5
#: The most points one toy fit takes without --no-limits: N_s = 100,000, a thousand times
#: the paper's largest (N_s = 100); ~30 MB of poses, an iterative fit of ~20 s.
MAX_POINTS = 500_000
#: The most timed single-pose calls per kind without --no-limits (each call's time is
#: kept; ~17 min at 1 ms a call): 500 times the defaults.
MAX_TIMED_CALLS = 1_000_000
#: Measured on the 2-core development machine: an iterative toy fit takes ~4e-5 s a
#: point (0.21 s at 5,000 points), a timed single-pose call up to ~1e-4 s at N_s = 100.
ITERATIVE_S_PER_POINT = 4e-5
CALL_S = 1e-4


def toy_plans(
    ns_list,
    methods,
    repeats: int,
    *,
    nn_seconds: float = 0.0,
    fits_per_ns: int = 1,
    kinds: int = 3,
    fits_option: str = "",
) -> tuple[list[Plan], Plan]:
    """The limits a toy run is checked against (points of its largest fit, timed calls
    per kind) and its whole plan (fits, about how long) for the announcement.

    Args:
        ns_list: the N_s values (``--ns``).
        methods: the methods fitted at each N_s.
        repeats: timed single-pose calls per kind (``--repeats``).
        nn_seconds: the NN fit's budget (``--max-seconds``), counted in full.
        fits_per_ns: fits of each method at each N_s (bench's ``--train-repeats``).
        kinds: the timed call kinds (forward, backward, velocity...).
        fits_option: how the inputs name ``fits_per_ns`` (``" x --train-repeats 5"``).
    """
    ns_max = max(ns_list)
    points = POINTS_PER_NS * ns_max
    checks = [
        Plan(
            what=f"--ns {ns_max}",
            amount=points,
            unit="points",
            limit=MAX_POINTS,
            why="N_s = 100,000, a thousand times the paper's largest fit",
            wall_s=ITERATIVE_S_PER_POINT * points,
            rate="for an iterative fit",
        ),
        Plan(
            what=f"--repeats {repeats}",
            amount=repeats,
            unit="timed calls per kind",
            limit=MAX_TIMED_CALLS,
            why="each call's time is kept; ~17 min a kind at 1 ms a call",
            wall_s=repeats * kinds * CALL_S,
            rate="for one mapping",
        ),
    ]
    fits = len(ns_list) * len(methods) * fits_per_ns
    wall = 0.0
    for ns in ns_list:
        for m in methods:
            fit = nn_seconds if m == "nn" else ITERATIVE_S_PER_POINT * POINTS_PER_NS * ns
            wall += fits_per_ns * fit + repeats * kinds * CALL_S
    run = Plan(
        what=f"{len(ns_list)} N_s x {len(methods)} method(s){fits_option}",
        amount=fits,
        unit="fits",
        limit=float("inf"),
        why="",
        wall_s=wall,
        rate="at most" if "nn" in methods else "",
    )
    return checks, run


@dataclass
class Row:
    """One method at one N_s: what was measured (times of one pose through the public API)."""

    method: str
    ns: int
    n_points: int
    train_s: float
    forward_ms: float
    backward_ms: float
    velocity_ms: float
    position_error_m: float
    orientation_error_rad: float
    converged: bool
    batch: dict | None = None

    def to_dict(self):
        d = asdict(self)
        d["paper"] = PAPER_TABLE_I.get(self.method, {}).get(self.ns)
        return d


def fit_method(
    method: str,
    ns: int,
    *,
    max_seconds: float = 120.0,
    seed: int = 0,
    progress: bool = False,
    flow_options: dict | None = None,
) -> Mapping:
    """Fit ``method`` ("iterative" or "nn", the Real NVP flow) on the toy scene, ``ns``
    points per object.

    ``flow_options`` are extra keyword arguments of ``FlowMapping.fit`` (architecture)."""
    local, remote, _ = toy_poses(ns)
    if method == "nn":
        return FlowMapping.fit(
            local,
            remote,
            max_seconds=max_seconds,
            seed=seed,
            progress=progress,
            **(flow_options or {}),
        )
    if method == "iterative":
        return IterativeMapping.fit(local, remote, progress=progress)
    raise ValueError(f"unknown method {method!r}; expected 'iterative' or 'nn'")


def warm_up(methods=("iterative", "nn")) -> None:
    """Fit each method once on a tiny budget, so that one-off start-up costs of a fresh
    process (numba compiling or loading its cache, torch's first operations) do not land in
    the first measured training time."""
    import warnings

    local, remote, _ = toy_poses(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for method in methods:
            if method == "nn":
                m = FlowMapping.fit(local, remote, max_seconds=0.2, progress=False)
            else:
                m = IterativeMapping.fit(local, remote)
            m.forward_velocity(
                local.positions, local.quaternions, np.zeros((5, 2)), np.zeros((5, 3))
            )
            m.backward_velocity(
                local.positions, local.quaternions, np.zeros((5, 2)), np.zeros((5, 3))
            )


def single_pose_times(mapping: Mapping, repeats: int = 500, seed: int = 0) -> dict[str, float]:
    """Median milliseconds of one ``forward``, ``backward`` and ``forward_velocity`` call on a
    single pose, over ``repeats`` different poses in the workspace."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    rng = np.random.default_rng(seed)
    P = rng.uniform(0.05, 0.95, (repeats, 2))
    yaw = rng.uniform(-np.pi, np.pi, repeats)
    Q = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], 1)
    V = rng.normal(size=(repeats, 2))
    W = np.zeros((repeats, 3))
    W[:, 2] = rng.normal(size=repeats)
    P2, Q2 = mapping.forward(P, Q)
    out = {}
    calls = {
        "forward_ms": lambda i: mapping.forward(P[i], Q[i]),
        "backward_ms": lambda i: mapping.backward(P2[i], Q2[i]),
        "velocity_ms": lambda i: mapping.forward_velocity(P[i], Q[i], V[i], W[i]),
    }
    for name, call in calls.items():
        call(0)  # warm up (numba compilation, caches)
        ts = np.empty(repeats)
        for i in range(repeats):
            t0 = time.perf_counter()
            call(i)
            ts[i] = time.perf_counter() - t0
        out[name] = float(np.median(ts) * 1e3)
    return out


def batch_rates(mapping: Mapping, n: int = 10_000, seed: int = 0) -> dict[str, float]:
    """Poses per second of ``forward``, ``backward`` and ``forward_velocity`` on one batch of
    ``n`` poses (best of three calls)."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(0.0, 1.0, (n, 2))
    yaw = rng.uniform(-np.pi, np.pi, n)
    Q = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], 1)
    V = rng.normal(size=(n, 2))
    W = np.zeros((n, 3))
    P2, Q2 = mapping.forward(P, Q)
    calls = {
        "forward_per_s": lambda: mapping.forward(P, Q),
        "backward_per_s": lambda: mapping.backward(P2, Q2),
        "velocity_per_s": lambda: mapping.forward_velocity(P, Q, V, W),
    }
    out = {}
    for name, call in calls.items():
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            call()
            best = min(best, time.perf_counter() - t0)
        out[name] = n / best
    return out


def measure(
    method: str,
    ns: int,
    *,
    max_seconds: float = 120.0,
    seed: int = 0,
    repeats: int = 500,
    progress: bool = False,
    flow_options: dict | None = None,
) -> tuple[Row, Mapping]:
    """Fit and time one method at one N_s."""
    m = fit_method(
        method, ns, max_seconds=max_seconds, seed=seed, progress=progress, flow_options=flow_options
    )
    r = m.fit_report
    t = single_pose_times(m, repeats)
    row = Row(
        method,
        ns,
        5 * ns,
        r.train_time_s,
        t["forward_ms"],
        t["backward_ms"],
        t["velocity_ms"],
        r.position_error_m,
        r.orientation_error_rad,
        bool(r.converged),
        batch_rates(m),
    )
    return row, m


def format_table(rows: list[Row]) -> str:
    """Markdown table: measured values beside the paper's (in parentheses)."""
    head = (
        "| method | N_s | train (s) | forward (ms) | backward (ms) | velocity (ms) | "
        "pos. err (mm) | ori. err (rad) | converged | 10k batch fwd / bwd / vel (poses/s) |"
    )
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        p = PAPER_TABLE_I.get(r.method, {}).get(r.ns, {})

        def cell(v, key, fmt, p=p):
            ref = p.get(key)
            return f"{v:{fmt}}" + ("" if ref is None else f" ({ref:g})")

        lines.append(
            f"| {METHOD_LABELS.get(r.method, r.method)} | {r.ns} | "
            f"{cell(r.train_s, 'train_s', '.3g')} | {cell(r.forward_ms, 'forward_ms', '.3f')} | "
            f"{cell(r.backward_ms, 'backward_ms', '.3f')} | "
            f"{cell(r.velocity_ms, 'velocity_ms', '.3f')} | {r.position_error_m * 1e3:.3f} | "
            f"{r.orientation_error_rad:.4f} | {'yes' if r.converged else 'NO'} | "
            + (" / ".join(f"{r.batch[k]:.3g}" for k in BATCH_KEYS) if r.batch else "")
            + " |"
        )
    lines.append("")
    lines.append(
        "Values in parentheses: the paper's Table I (i7-7700HQ). Times are medians of "
        "one pose through the public API."
    )
    return "\n".join(lines)
