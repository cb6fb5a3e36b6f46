"""The ``run`` section of the valve experiment's config: how a trial is simulated.

A typed dataclass, loadable with ``pydrake.common.yaml.yaml_load_typed``. The defaults
reproduce the standard run exactly (the same diagram, the same logs).
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
import math
import os
from dataclasses import dataclass

#: ``operator.kind`` choices: the scripted operator of the standard run, or one who aims
#: by what it sees (through a camera for the direct baseline).
OPERATORS = ("ideal", "camera")

#: Drake's discrete contact approximations (MultibodyPlantConfig).
CONTACT_APPROXIMATIONS = ("sap", "tamsi", "lagged", "similar")


def parse_eval_latency(text) -> tuple[float, bool]:
    """``"none"``, ``"measured"`` or a latency in milliseconds -> ``(latency_s, measured)``.

    Raises:
        ValueError: anything else (a one-line message naming ``--eval-latency``).
    """
    s = str(text).strip().lower()
    if s == "none":
        return 0.0, False
    if s == "measured":
        return 0.0, True
    try:
        ms = float(s)
    except ValueError:
        ms = math.nan
    if not math.isfinite(ms) or ms < 0:
        raise ValueError(
            f"--eval-latency must be none, measured or a latency in ms >= 0; got {text!r}"
        )
    return ms * 1e-3, False


def check_reference_rate(rate_hz: float, time_step: float = 1e-3) -> float:
    """The reference period ``1 / rate_hz`` (s), which must be a multiple of ``time_step``.

    Raises:
        ValueError: a non-positive rate, above the 1 kHz control loop, or one whose period
            is not a whole number of control ticks (a one-line message).
    """
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        rate = math.nan
    if not math.isfinite(rate) or rate <= 0:
        raise ValueError(f"--reference-rate-hz must be a positive number, got {rate_hz!r}")
    ticks = 1.0 / (rate * time_step)
    if ticks < 1 - 1e-9 or abs(ticks - round(ticks)) > 1e-6:
        raise ValueError(
            f"--reference-rate-hz {rate_hz:g}: the period must be a whole number of "
            f"{time_step * 1e3:g} ms control ticks (e.g. 1000, 500, 250, 100, 50)"
        )
    return round(ticks) * time_step


@dataclass
class RunConfig:
    """How the trials of a valve run are simulated (config path ``run``).

    Attributes:
        reference_rate_hz: rate of the reference holds (the paper's 100 Hz; 1000
            evaluates both mappings at every 1 ms control tick).
        eval_latency: ``"none"`` (evaluation takes no simulated time, the default),
            ``"measured"`` (each evaluation's wall-clock time) or a latency in ms.
        contact_approximation: the plants' discrete contact solver (``MultibodyPlantConfig``
            ``discrete_contact_approximation``): ``"sap"`` (the default, every reported
            result) or ``"tamsi"``, ``"lagged"``, ``"similar"``. ``tamsi`` is ~30 % faster
            here (BENCHMARKS.md, real-time factor) and changes the contact forces.
        local_joint_damping: the local robot's joint damping (Nm s/rad), standing in for
            the Panda's joint friction; the remote robot keeps its default.
        local_posture_stiffness: the local robot's null-space posture spring toward its
            start posture (Nm/rad); 0 is off.
        parallel_sides: simulate each side in its own process, the two in lockstep at the
            reference samples (:mod:`~drake_teleop.teleop.split`): the same
            results in less wall time on two free cores (BENCHMARKS.md). ``True``: two
            processes (refused where the run cannot be split), ``False``: one, ``None``
            (auto, the default): two when the run can be split and two cores are free
            (``drake-teleop valve`` decides once per run, :func:`choose_parallel_sides`,
            and says which in ``summary.json``; a library call of ``run_trial`` takes it
            as one process). A run can be split with simulated robots, the ideal
            (scripted) operator, no Meshcat, no recording and no moving blocks; the
            trial's ``cpu_time_s`` is then the local process's.
    """

    reference_rate_hz: float = 100.0
    eval_latency: str = "none"
    contact_approximation: str = "sap"
    local_joint_damping: float = 1.0
    local_posture_stiffness: float = 2.0
    parallel_sides: bool | None = None


__all__ = [
    "CONTACT_APPROXIMATIONS",
    "OPERATORS",
    "RunConfig",
    "check_reference_rate",
    "choose_parallel_sides",
    "parse_eval_latency",
]


def choose_parallel_sides(
    requested: bool | None,
    *,
    meshcat: bool = False,
    moving: bool = False,
    camera: bool = False,
    lcm: bool = False,
    record: bool = False,
    cpus: int | None = None,
    load: float | None = None,
) -> tuple[bool, str]:
    """Whether a run simulates its two sides in two processes, and the summary's words.

    ``requested`` ``True`` or ``False`` is taken as it is (the config checks refuse a
    ``True`` the run cannot honour); ``None`` (auto) gives two processes when nothing
    needs both sides in one process and two cores are free: the cores this process may
    use less the 1-minute load average, at least 1.5 (a run started beside another busy
    process stays in one).

    Args:
        requested: ``run.parallel_sides``.
        meshcat: the run draws both sides in one viewer.
        moving: the blocks move and a learned mapping is re-fitted online.
        camera: the camera operator (it reads both sides at every step).
        lcm: a side is a robot over LCM.
        record: the run is recorded (the recorder reads both sides).
        cpus, load: the machine's usable cores and load (default: this machine's now).

    Returns:
        ``(parallel, layout)``: ``layout`` says which and why, in one line.
    """
    if requested is True:
        return True, "two processes, one per side (run.parallel_sides: true)"
    if requested is False:
        return False, "one process (run.parallel_sides: false)"
    blockers = [
        (meshcat, "--meshcat draws both sides from one process"),
        (moving, "the blocks move and the online re-fit watches both sides"),
        (camera, "the camera operator reads both sides at every step"),
        (lcm, "a robot over LCM"),
        (record, "the recorder reads both sides"),
    ]
    for blocked, why in blockers:
        if blocked:
            return False, f"one process (auto: {why})"
    if cpus is None:
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if load is None:
        load = os.getloadavg()[0]
    free = cpus - load
    if free >= 1.5:
        return True, f"two processes, one per side (auto: {free:.1f} of {cpus} cores free)"
    return False, (
        f"one process (auto: {max(free, 0.0):.1f} of {cpus} cores free, load {load:.2f}; "
        "two processes need two)"
    )
