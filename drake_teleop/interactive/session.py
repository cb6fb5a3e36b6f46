"""A person in the loop: the valve scene driven from the browser, paced to real time (a
pick-and-place task's session is built in :mod:`.pick_session` and run here).

:func:`build_session` builds the valve scene's bilateral diagram without a scripted
operator (``script=None``) and connects a :class:`~drake_teleop.operators.meshcat_operator.
MeshcatOperator` to its ``local_applied_spatial_force`` and ``gripper_width_command``
inputs; the page shows both worlds side by side, the valves, the local workspace grid and
its image under the mapping, the hand target as a ghost gripper and the operator's force.
:func:`run_session` simulates at real time until the Stop button, Ctrl-C or a duration,
then writes the logs, ``summary.json`` and an HTML replay like a ``valve`` run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_teleop.common import interrupt
from drake_teleop.common.io import jsonable, savez_atomic, write_json_atomic, write_text_atomic
from drake_teleop.interactive.episode import OPERATOR_SIGNALS, session_metadata
from drake_teleop.interactive.logs import (
    session_summary,
)
from drake_teleop.operators.meshcat_operator import MeshcatOperator
from drake_teleop.operators.meshcat_operator_config import MeshcatOperatorConfig
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.episodes.record import trial_extension
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import cube_grid, grasp_transforms
from drake_teleop.tasks.valve.trial_setup import (
    ReplayExtension,
    check_replay_paths,
    make_config,
)
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.handles import logs_to_dict
from drake_teleop.teleop.meshcat_view import draw_workspace_grid

#: Labels of the page's status line (a button, the one text the controls panel shows).
STATUS_OK = "status: real time"
STATUS_BEHIND = "status: BEHIND real time"
#: Readouts (sliders the session sets; dragging them does nothing): the real-time rate
#: over the last second, and the simulated time.
RATE_READOUT = "real-time rate (x)"
TIME_READOUT = "sim time (s)"
#: Below this real-time rate (over the last second) the page says the simulation is behind.
BEHIND_RATE = 0.9


@dataclass
class InteractiveSession:
    """A built session: the diagram and what :func:`run_session` needs.

    Attributes:
        diagram: the root diagram (the bilateral diagram plus the operator and loggers).
        teleop: the bilateral diagram's handles.
        operator: the :class:`MeshcatOperator`.
        meshcat: the page's Meshcat.
        scene, method, mapping, fit_info: what the session runs (``scene``: ``None`` in a
            pick-and-place task's session).
        loggers: the operator's loggers (``operator_wrench``, ``operator_hand_target``).
        replay: the replay extension (its animation fills during the run).
        recording: the :class:`~drake_teleop.recording.session.Recording` the session
            records its run into as one episode, or ``None``.
        record_config: the recording's settings (``None`` without a recording).
        task: the pick-and-place task the session runs (``None`` in a valve scene).
        judge: ``callable(root_context) -> dict``, the task's verdict at the end (its
            success predicates: ``summary.json``'s ``task``), or ``None``.
    """

    diagram: object
    teleop: object
    operator: object
    meshcat: object
    scene: ValveSceneConfig | None
    method: str
    mapping: object
    fit_info: dict
    loggers: dict
    replay: ReplayExtension
    recording: object = None
    record_config: object = None
    task: object = None
    judge: object = None


def add_meshcat_operator(builder, teleop, meshcat, X_WE0, operator_config, *, to_recorder=False):
    """Adds the page's :class:`MeshcatOperator` beside the bilateral diagram ``teleop``
    (already in ``builder``) and connects it as the local robot's operator: the local end
    effector's pose and velocity in, the applied force and the gripper command out, and
    loggers of its wrench and hand target.

    Args:
        X_WE0: the local end effector's start pose (the sliders' origin).
        to_recorder: also feed the wrench and hand target to the recorder inside
            ``teleop`` (its ``recorder_*`` inputs: a recorded session).

    Returns:
        ``(operator, loggers)``: the operator and ``{signal name: logger}``.
    """
    from pydrake.systems.primitives import LogVectorOutput

    config = teleop.config
    operator = builder.AddSystem(
        MeshcatOperator(
            meshcat,
            teleop.plants["local"],
            teleop.robots["local"].end_effector_frame,
            X_WE0,
            operator_config,
            initial_gripper_width=config.operator.initial_gripper_width,
        )
    )
    operator.set_name("meshcat_operator")
    d = teleop.diagram
    builder.Connect(d.GetOutputPort("local_ee_pose"), operator.GetInputPort("ee_pose"))
    builder.Connect(d.GetOutputPort("local_ee_velocity"), operator.GetInputPort("ee_velocity"))
    builder.Connect(
        operator.GetOutputPort("applied_spatial_force"),
        d.GetInputPort("local_applied_spatial_force"),
    )
    builder.Connect(
        operator.GetOutputPort("gripper_width"), d.GetInputPort("gripper_width_command")
    )
    signals = (("wrench", "operator_wrench"), ("hand_target", "operator_hand_target"))
    if to_recorder:
        # The recorder sits in the bilateral diagram; this operator outside it.
        for port, name in signals:
            builder.Connect(operator.GetOutputPort(port), d.GetInputPort(f"recorder_{name}"))
    loggers = {}
    for port, name in signals:
        logger = LogVectorOutput(operator.GetOutputPort(port), builder, config.log_period)
        logger.set_name(f"{name}_logger")
        loggers[name] = logger
    return operator, loggers


def build_session(
    scene: ValveSceneConfig,
    method: str,
    meshcat,
    *,
    operator_config=None,
    use_cache: bool = True,
    fps: float = 25.0,
    recording=None,
) -> InteractiveSession:
    """Fits the mapping on ``scene`` and builds the person-in-the-loop diagram.

    Args:
        scene: the valve scene (nominal: no trial perturbation).
        method: ``"iterative"``, ``"nn"`` or ``"direct"``.
        meshcat: the page's Meshcat.
        operator_config: a :class:`MeshcatOperatorConfig` (default controls).
        use_cache: read/write the NN mapping cache.
        fps: how many frames a second the visualizers send the page.
        recording: a :class:`~drake_teleop.recording.session.Recording`
            (:func:`~drake_teleop.interactive.episode.make_session_recording`): the run
            is recorded into it as one episode.
    """
    from pydrake.geometry import MeshcatAnimation
    from pydrake.systems.framework import DiagramBuilder

    if method not in valve_fits.METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {valve_fits.METHODS}")
    t0 = time.perf_counter()
    mapping, fit_info = valve_fits.fit_mapping(
        method, scene, cache_dir=None if use_cache else False
    )
    fit_info = {**fit_info, "fit_wall_s": time.perf_counter() - t0}
    config, X_WE0 = make_config(scene, method, mapping, valve_trials.TrialParams())
    operator_config = MeshcatOperatorConfig() if operator_config is None else operator_config
    # The bilateral config's operator parameters are the hand's (one spring law).
    config.operator = operator_config.hand
    config.meshcat_publish_period = 1.0 / fps
    replay = ReplayExtension(MeshcatAnimation(frames_per_second=25))
    extensions = [replay]
    if recording is not None:
        robots = {side: getattr(config, side).robot for side in ("local", "remote")}
        extensions.append(
            trial_extension(
                recording,
                method,
                scene,
                robots,
                len(scene.remote.valves),
                external=OPERATOR_SIGNALS,
            )
        )
    # 25 frames a second by default: smooth to a person, and fewer than half the messages
    # of Drake's 64 (a page on a slow machine falls behind a faster stream).
    teleop = MakeBilateralTeleopDiagram(
        config,
        mapping,
        script=None,
        meshcat=meshcat,
        extensions=extensions,
    )
    builder = DiagramBuilder()
    builder.AddSystem(teleop.diagram)
    operator, loggers = add_meshcat_operator(
        builder, teleop, meshcat, X_WE0, operator_config, to_recorder=recording is not None
    )
    diagram = builder.Build()
    diagram.set_name("interactive_teleop")

    center = np.mean([X.translation() for X in grasp_transforms(scene, "local")], axis=0)
    grid = cube_grid(center + [0.0, 0.0, 0.05], half_size=0.2, n=5)
    draw_workspace_grid(meshcat, grid, mapping, config)
    return InteractiveSession(
        diagram=diagram,
        teleop=teleop,
        operator=operator,
        meshcat=meshcat,
        scene=scene,
        method=method,
        mapping=mapping,
        fit_info=fit_info,
        loggers=loggers,
        replay=replay,
        recording=recording,
        record_config=None if recording is None else recording.config,
    )


class _ReferenceWatch:
    """Simulator monitor: the wall clock of every step, and each change of the remote
    reference hold with the wall time it was seen (for the input-latency measurement).

    A monitor rather than a logger because a logger publishes before the hold's update at
    the same time (10 ms late) and knows nothing of wall time.
    """

    def __init__(self, session: InteractiveSession):
        self._holds = [session.teleop.holds[f"remote_reference_{w}"] for w in ("pose", "velocity")]
        self._session = session
        self.step_t: list[float] = []
        self.step_wall: list[float] = []
        self.change_t: list[float] = []
        self.change_wall: list[float] = []
        self.change_value: list[np.ndarray] = []
        self._last = None
        self._contexts = None

    def __call__(self, root_context):
        from pydrake.systems.framework import EventStatus

        now = time.time()
        t = root_context.get_time()
        self.step_t.append(t)
        self.step_wall.append(now)
        if self._contexts is None:
            self._contexts = [h.GetMyContextFromRoot(root_context) for h in self._holds]
        value = np.concatenate([ctx.get_discrete_state_vector().value() for ctx in self._contexts])
        if self._last is None or not np.array_equal(value, self._last):
            self._last = value
            self.change_t.append(t)
            self.change_wall.append(now)
            self.change_value.append(value)
        return EventStatus.Succeeded()

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "wall_clock_t": np.array(self.step_t),
            "wall_clock": np.array(self.step_wall),
            "remote_reference_change_t": np.array(self.change_t),
            "remote_reference_change_wall": np.array(self.change_wall),
            "remote_reference_change": np.array(self.change_value).reshape(-1, 13),
        }


def _set_status(meshcat, old: str | None, new: str) -> str:
    if old != new:
        if old is not None:
            meshcat.DeleteButton(old)
        meshcat.AddButton(new)
    return new


def _signal_name() -> str:
    """The signal that stopped the session: the one :mod:`~drake_teleop.common.interrupt`
    recorded, else SIGINT (Python's own ``KeyboardInterrupt``)."""
    return interrupt.reason() or "SIGINT"


def run_session(
    session: InteractiveSession,
    *,
    out: Path,
    duration: float | None = None,
    progress: bool = True,
    on_start=None,
    wait_for_page: bool = False,
) -> dict:
    """Simulates ``session`` at real time until Stop, Ctrl-C (or SIGTERM) or ``duration``,
    then writes ``out/summary.json``, ``out/logs/interactive_<method>.npz``,
    ``out/replay_<method>.html`` and the mapping, ``out/mapping_<method>.npz``. A signal
    that ended it is in the summary: ``"complete": false``, ``stop_reason``
    ``"interrupted (SIGTERM)"`` (or SIGINT).

    Args:
        session: from :func:`build_session`.
        out: the output folder (created).
        duration: simulated seconds (default: until Stop or Ctrl-C).
        progress: show a tqdm bar of the simulated time.
        on_start: called once the simulation is about to start (e.g. to print a line).
        wait_for_page: start the clock only once a browser has connected to the page
            (Ctrl-C while waiting ends the session with nothing simulated).

    With a recording (:attr:`InteractiveSession.recording`) the run is one episode of its
    dataset, saved however the session ended (Stop, ``duration`` or a signal: ``complete``
    and ``stop_reason`` in its metadata say which) once it has simulated any time, and the
    dataset is finalized even when the session raises (then without the episode), so
    that it loads with every episode saved before. ``summary["recording"]`` names the
    dataset and the episode.

    Returns:
        The summary (as written).
    """
    try:
        return _run_session(
            session,
            out=out,
            duration=duration,
            progress=progress,
            on_start=on_start,
            wait_for_page=wait_for_page,
        )
    finally:
        if session.recording is not None:
            session.recording.close()


def _run_session(session, *, out, duration, progress, on_start, wait_for_page) -> dict:
    from pydrake.systems.analysis import Simulator
    from tqdm import tqdm

    out = Path(out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    mc, teleop = session.meshcat, session.teleop
    sim = Simulator(session.diagram)
    ctx = sim.get_mutable_context()
    teleop.initialize_holds(ctx)
    sim.set_target_realtime_rate(1.0)
    watch = _ReferenceWatch(session)
    sim.set_monitor(watch)
    if session.recording is not None:
        # Opened now (lerobot's import takes seconds), not at the first frame, mid-run.
        session.recording.begin()
    sim.Initialize()
    teleop.place_worlds()
    mc.AddSlider(RATE_READOUT, 0.0, 2.0, 0.01, 1.0)
    mc.AddSlider(TIME_READOUT, 0.0, 1e6, 0.01, 0.0)
    status = _set_status(mc, None, STATUS_OK)
    behind_s = 0.0
    op = session.operator
    op_ctx = op.GetMyContextFromRoot(ctx)
    bar = tqdm(
        total=duration,
        desc="interactive",
        unit="sim s",
        disable=not progress,
        dynamic_ncols=True,
        bar_format="{l_bar}{bar}| {n:.1f}/{total_fmt} sim s [{elapsed}{postfix}]"
        if duration
        else "{desc}: {n:.1f} sim s [{elapsed}{postfix}]",
    )
    reason = "duration"
    try:
        while wait_for_page and mc.GetNumActiveConnections() == 0:
            if interrupt.requested():
                raise KeyboardInterrupt
            time.sleep(0.05)
    except KeyboardInterrupt:
        reason, duration = f"interrupted ({_signal_name()}) before a page connected", 0.0
    if on_start is not None:
        on_start()
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    window = (wall0, 0.0)
    chunk = 0.05
    try:
        while True:
            t = ctx.get_time()
            if duration is not None and t >= duration - 1e-9:
                break
            if op.GetOutputPort("stop").Eval(op_ctx)[0] > 0.5:
                reason = "stop button"
                break
            # Inside interrupt.graceful_signals a signal only sets the flag: read it at
            # every chunk (50 ms of real time).
            if interrupt.requested():
                reason = f"interrupted ({_signal_name()})"
                break
            # On the chunk grid (k * chunk, not a running sum): a session then stops at
            # the same float as a periodic event due then (a recording's frame at
            # k / rate), which a summed time can miss by a rounding error.
            t_next = chunk * (int(t / chunk + 1e-9) + 1)
            if duration is not None:
                t_next = min(t_next, duration)
            sim.AdvanceTo(t_next)
            bar.update(t_next - t)
            if int(t_next / 0.25 + 1e-9) != int(t / 0.25 + 1e-9):
                mc.SetSliderValue(TIME_READOUT, round(t_next, 2))
            now = time.perf_counter()
            if now - window[0] >= 1.0:
                rate = (t_next - window[1]) / (now - window[0])
                if rate < BEHIND_RATE:
                    behind_s += now - window[0]
                mc.SetSliderValue(RATE_READOUT, round(min(rate, 2.0), 2))
                status = _set_status(mc, status, STATUS_BEHIND if rate < BEHIND_RATE else STATUS_OK)
                bar.set_postfix_str(f"{rate:.2f}x real time")
                window = (now, t_next)
    except KeyboardInterrupt:
        reason = f"interrupted ({_signal_name()})"
    bar.close()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    t_end = ctx.get_time()

    recorder = session.replay.recorder
    check_replay_paths(mc, recorder, recorder.GetMyContextFromRoot(ctx))
    mc.SetAnimation(session.replay.animation)
    replay = out / f"replay_{session.method}.html"
    write_text_atomic(replay, mc.StaticHtml())

    logs = logs_to_dict(teleop, ctx)
    for name, logger in session.loggers.items():
        log = logger.FindLog(ctx)
        logs[f"{name}_t"] = np.array(log.sample_times())
        logs[name] = np.array(log.data()).T
    logs.update(watch.arrays())
    savez_atomic(out / "logs" / f"interactive_{session.method}.npz", **logs)
    # The mapping the session ran, for analysis (e.g. its Jacobian along the path).
    session.mapping.save(out / f"mapping_{session.method}.npz", overwrite=True)
    summary = session_summary(session, logs, reason, t_end, wall, cpu, behind_s)
    if session.judge is not None:
        summary["task"] = jsonable(session.judge(ctx))
    rec = session.recording
    if rec is not None:
        # A session that simulated nothing (stopped while waiting for a page) is no
        # episode.
        index = rec.end(
            session_metadata(session, summary, session.record_config),
            keep=t_end > 0.0,
            mapping=session.mapping,
        )
        summary["recording"] = {"dataset": str(rec.root), "episode_index": index}
    write_json_atomic(out / "summary.json", summary)
    return summary


__all__ = [
    "InteractiveSession",
    "build_session",
    "run_session",
]
