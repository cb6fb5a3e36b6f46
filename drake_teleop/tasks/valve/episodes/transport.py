"""Transporting a recorded valve episode to new layouts of the valve block.

A recorded episode's hand path (the operator's hand target, the action that drove the
local robot, and its gripper command) is relative to the grasps the operator aimed at, in
the local world: the local valves' grasps for a learned mapping, the remote valves'
grasps pulled back through the base transform for the direct baseline
(:func:`~drake_teleop.tasks.valve.script.operator_targets`). A new layout moves the remote
valve block (position and yaw, valves riding on it); its grasps, pulled back the same
way, are where the transported path must go.

Two ways to move the path there:

* **a mapping** (``iterative`` or ``nn``): fitted from the source grasps to the new ones
  with the valve runner's fit settings, evaluated as the playback runs: positions through
  ``phi_x``, orientations through ``g``, velocities through ``J`` (and ``W``), the gripper
  command and the timing unchanged (:class:`MappedHandTargetTrajectory`);
* **the rigid baseline** (MimicGen's per-segment transforms): the path cut at the grasp
  and release events of the gripper command, each segment moved rigidly with the valve it
  acts on (the one grasped at the segment's grasp: the approach before it, the turn after
  it, and the retreat after a release belongs to the next grasp's valve, the last one to
  the last valve), and a linear interpolation of a configurable length inserted between
  consecutive segments, from where the one ends to where the next begins
  (:func:`rigid_path`).

The transported path is then executed in physics: the recorded trial is rebuilt as
``drake-teleop replay`` rebuilds it, as a direct-mapping bilateral run whose local robot
is held by the playback of the transported path
(:class:`~drake_teleop.recording.playback.PlaybackOperator`, the recorded hand's
impedance) and whose remote robot, under the same impedance controller, turns the valves
of the new layout with contact. The direct run is a rigid, known transform between the
local hand and the remote robot, so what moves the motion to the new layout is the
transport alone. Success is the valve task's predicate: every task valve turned at least
:data:`~drake_teleop.tasks.valve.metrics.SUCCESS_ANGLE_DEG`. :mod:`.transport_run`
runs episodes x layouts x methods and writes the summary and the dataset.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.common.config_io import load_typed_text
from drake_teleop.common.errors import InputError
from drake_teleop.mappings import FlowMapping, IterativeMapping
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import Poses
from drake_teleop.recording.playback import HandTargetTrajectory, playback_operator_factory
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.episodes.replay import open_episode
from drake_teleop.tasks.valve.experiment_config import (
    IterativeFitConfig,
    NNFitConfig,
    OutputConfig,
    fit_overrides,
)
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError, ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import (
    base_transform,
    handle_end_transforms,
)
from drake_teleop.tasks.valve.script import operator_targets
from drake_teleop.tasks.valve.trial import run_trial

__all__ = [
    "BASELINES",
    "METHODS",
    "Layout",
    "MappedHandTargetTrajectory",
    "SourceEpisode",
    "TransportError",
    "apply_layout",
    "check_layout",
    "check_valve_episode",
    "fit_transport",
    "gripper_events",
    "layout_poses",
    "layout_targets",
    "map_samples",
    "load_source",
    "rigid_path",
    "run_config",
    "run_transported",
    "sample_layouts",
    "target_accel",
]

#: The mapping methods a path can be transported with, and the baseline.
METHODS = ("iterative", "nn")
BASELINES = ("rigid",)

_POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")


class TransportError(InputError):
    """A dataset, episode or option that cannot be transported (one line)."""


@dataclasses.dataclass
class Layout:
    """A layout of the valve block: where the remote block stands in its world, and
    optionally where each valve stands on it.

    Attributes:
        xyz: the block's centre (m).
        yaw_deg: its yaw (roll and pitch stay the source block's).
        valve_offsets: per valve ``[dx, dy, dhandle_deg]``: its mount moved in the
            block's x and y (m) and its handle's zero turned, from the source's; empty:
            the valves ride on the block as they were.
    """

    xyz: list[float]
    yaw_deg: float
    valve_offsets: list[list[float]] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class SourceEpisode:
    """A recorded valve episode, as much of it as a transport needs.

    Attributes:
        root: the dataset folder; ``episode``: the episode's index.
        metadata: its line of the dataset's episode metadata.
        config: the experiment's config it was recorded with.
        scene: the trial's (perturbed) scene: the source layout.
        nominal: the nominal scene it was perturbed from (what the scene checks judge,
            as ``run_trial`` judges it: a perturbation may bring two valves a millimetre
            closer than the checks allow).
        robots: ``{"local": RobotConfig, "remote": RobotConfig}``.
        trial: the trial's parameters (its valve perturbation, relative to the block,
            is the same in every layout).
        method: the recorded mapping's kind.
        t, poses, widths: the recorded hand target (``(N,)``, ``(N, 7)``, ``(N,)``).
        t_done: when the recorded operator was done (s).
        fps: the recording's rate.
    """

    root: Path
    episode: int
    metadata: dict
    config: object
    scene: ValveSceneConfig
    nominal: ValveSceneConfig
    robots: dict
    trial: valve_trials.TrialParams
    method: str
    t: np.ndarray
    poses: np.ndarray
    widths: np.ndarray
    t_done: float
    fps: int


def check_valve_episode(m: dict, k: int) -> None:
    """Raises :class:`TransportError` unless the metadata ``m`` of episode ``k`` is a
    replayable valve episode (recorded by ``drake-teleop valve``)."""
    if m.get("source") == "interactive":
        raise TransportError(
            f"episode {k} is an interactive session: no experiment config to rebuild its "
            "trial from; transport episodes recorded by drake-teleop valve"
        )
    for key in ("experiment_yaml", "scene_yaml", "robots_yaml", "trial", "metrics"):
        if key not in m:
            raise TransportError(
                f"episode {k}: its metadata has no {key}: not a valve episode recorded by "
                "drake-teleop valve (transport supports the valve task only)"
            )
    try:
        load_typed_text(ValveSceneConfig, m["scene_yaml"], f"episode {k}: scene_yaml",
                        what="valve scene")  # fmt: skip
    except InputError as e:
        raise TransportError(
            f"episode {k}: its scene is not a valve scene ({e}); transport supports the "
            "valve task only"
        ) from None


def load_source(root: Path, k: int = 0) -> SourceEpisode:
    """Episode ``k`` of the dataset at ``root``, checked to be a valve episode.

    Raises:
        TransportError: no such episode, or not a valve episode.
        DatasetError: not a dataset LeRobot loads.
    """
    root = Path(root)
    ep = open_episode(root, k, error=TransportError, check=check_valve_episode)
    m = ep.metadata
    return SourceEpisode(
        root=root,
        episode=k,
        metadata=m,
        config=ep.config,
        scene=valve_trials.perturb_scene(ep.scene, ep.trial),
        nominal=ep.scene,
        robots=ep.robots,
        trial=ep.trial,
        method=m["method"],
        t=ep.frames["t"],
        poses=ep.hand_target,
        widths=ep.gripper_command,
        t_done=float(m["metrics"]["sim_time_s"]),
        fps=int(ep.ds.fps),
    )


# ----- layouts ---------------------------------------------------------------------------


def apply_layout(scene: ValveSceneConfig, layout: Layout) -> ValveSceneConfig:
    """A copy of ``scene`` with its remote block at ``layout`` (valves riding on it, each
    moved on it by the layout's ``valve_offsets``)."""
    out = copy.deepcopy(scene)
    out.remote.block.xyz = [float(v) for v in layout.xyz]
    rpy = list(out.remote.block.rpy_deg)
    out.remote.block.rpy_deg = [rpy[0], rpy[1], float(layout.yaw_deg)]
    if layout.valve_offsets and len(layout.valve_offsets) != len(out.remote.valves):
        raise TransportError(
            f"the layout moves {len(layout.valve_offsets)} valves; the scene has "
            f"{len(out.remote.valves)}"
        )
    for v, (dx, dy, dh) in zip(out.remote.valves, layout.valve_offsets, strict=False):
        v.xyz = [v.xyz[0] + float(dx), v.xyz[1] + float(dy), v.xyz[2]]
        v.handle_deg = v.handle_deg + float(dh)
    return out


def check_layout(src: SourceEpisode, layout: Layout) -> None:
    """Raises ``SceneError`` unless the nominal scene with its block at ``layout`` passes
    the valve scene's checks with the episode's robots."""
    check_scene(apply_layout(src.nominal, layout), src.robots)


def sample_layouts(
    src: SourceEpisode,
    n: int,
    seed: int = 0,
    *,
    xy_range_m: float = 0.08,
    yaw_range_deg: float = 25.0,
    valve_jitter_m: float = 0.0,
    handle_jitter_deg: float = 0.0,
    max_tries: int = 200,
) -> list[Layout]:
    """``n`` layouts of the remote valve block of the episode ``src``, drawn from ``seed``.

    Each is the source block moved by ``U(-xy_range_m, xy_range_m)`` in x and y (z is
    kept: the block stands where it stood) and turned by ``U(-yaw_range_deg,
    yaw_range_deg)`` about the vertical, kept only if the scene passes the valve scene's
    checks (:func:`check_layout`: every grasp in the remote robot's comfortable
    workspace, the valves far enough apart). With ``valve_jitter_m`` or
    ``handle_jitter_deg``, each valve is also moved on the block by ``U(-valve_jitter_m,
    valve_jitter_m)`` in the block's x and y and its handle's zero turned by
    ``U(-handle_jitter_deg, handle_jitter_deg)``: the valves no longer move as one.

    Raises:
        TransportError: fewer than ``n`` layouts passed in ``max_tries * n`` draws.
    """
    rng = np.random.default_rng(seed)
    block = src.scene.remote.block
    out: list[Layout] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > max_tries * max(n, 1):
            raise TransportError(
                f"only {len(out)} of {n} layouts within the remote robot's reach in "
                f"{tries - 1} draws (--xy-range {xy_range_m}, --yaw-range-deg {yaw_range_deg})"
            )
        d = rng.uniform(-1.0, 1.0, 3)
        layout = Layout(
            xyz=[block.xyz[0] + xy_range_m * d[0], block.xyz[1] + xy_range_m * d[1],
                 block.xyz[2]],
            yaw_deg=float(block.rpy_deg[2] + yaw_range_deg * d[2]),
        )  # fmt: skip
        if valve_jitter_m > 0 or handle_jitter_deg > 0:
            e = rng.uniform(-1.0, 1.0, (len(src.scene.remote.valves), 3))
            scale = np.array([valve_jitter_m, valve_jitter_m, handle_jitter_deg])
            layout.valve_offsets = (e * scale).tolist()
        try:
            check_layout(src, layout)
        except SceneError:
            continue
        out.append(layout)
    return out


def layout_targets(scene: ValveSceneConfig, method: str) -> list:
    """The grasps a hand path of ``method`` aims at, in the local world, one per valve
    (:func:`~drake_teleop.tasks.valve.script.operator_targets`)."""
    return operator_targets(method, scene)


def layout_poses(scene: ValveSceneConfig, method: str) -> Poses:
    """The transport's fit data in the local world: each valve's grasp (as
    :func:`layout_targets`), and the two handle ends when the scene fits on them
    (``fit_points: axis_and_handle_ends``), as the valve runner's fit."""
    transforms = list(layout_targets(scene, method))
    if scene.fit_points == "axis_and_handle_ends":
        side = "remote" if method == "direct" else "local"
        X = base_transform(scene).inverse() if method == "direct" else RigidTransform()
        transforms += [X.multiply(E) for pair in handle_end_transforms(scene, side) for E in pair]
    p = np.array([T.translation() for T in transforms])
    q = np.array([T.rotation().ToQuaternion().wxyz() for T in transforms])
    return Poses(p, quat.normalize(q))


# ----- the mapping ----------------------------------------------------------------------


def fit_transport(method: str, source: Poses, target: Poses, config=None):
    """The mapping from the source layout's fit data to the new layout's: the valve
    runner's fit (its settings, and the config's ``fit`` overrides); the NN is not
    cached (its cache is keyed by scenes)."""
    if method == "iterative":
        over = {} if config is None else fit_overrides(config.fit.iterative, IterativeFitConfig())
        return IterativeMapping.fit(source, target, **{**valve_fits.ITERATIVE_SETTINGS, **over})
    if method == "nn":
        over = {} if config is None else fit_overrides(config.fit.nn, NNFitConfig())
        return FlowMapping.fit(source, target, progress=False,
                               **{**valve_fits.NN_SETTINGS, **over})  # fmt: skip
    raise ValueError(f"unknown transport method {method!r}; choose from {METHODS}")


class MappedHandTargetTrajectory:
    """A recorded hand target mapped to another layout as it is played back.

    At each time the recorded target (:class:`HandTargetTrajectory`: pose, twist,
    gripper command) is mapped: ``p -> phi_x(p)``, ``q -> g(p) q``, ``v -> J v``,
    ``w -> R(g) w + W v``; the gripper command and the timing are the recording's.

    Args:
        recorded: the recorded :class:`HandTargetTrajectory`.
        mapping: the transport's mapping (source layout -> new layout, local world).
    """

    def __init__(self, recorded: HandTargetTrajectory, mapping):
        self._recorded = recorded
        self._mapping = mapping
        self._buf = np.zeros(14)
        self.t = recorded.t

    @property
    def t_end(self) -> float:
        return self._recorded.t_end

    def target(self, time: float, out: np.ndarray) -> None:
        """Writes ``[p (3), q (4), w (3), v (3), width (1)]`` at ``time`` into ``out``."""
        b = self._buf
        self._recorded.target(time, b)
        p2, q2, v2, w2 = self._mapping.forward_with_velocity(b[:3], b[3:7], b[10:13], b[7:10])
        out[:3] = p2
        out[3:7] = q2
        out[7:10] = w2
        out[10:13] = v2
        out[13] = b[13]


def map_samples(mapping, poses: np.ndarray) -> np.ndarray:
    """The ``(N, 7)`` poses ``[p, q_wxyz]`` mapped through ``mapping`` (positions through
    ``phi_x``, orientations through ``g``)."""
    p2, q2 = mapping.forward(poses[:, :3], quat.normalize(poses[:, 3:7]))
    return np.hstack([p2, q2])


# ----- the rigid baseline ---------------------------------------------------------------


def gripper_events(widths: np.ndarray) -> list[tuple[int, str]]:
    """The grasp and release events of a gripper command: ``(index, "grasp" | "release")``
    at the first sample past the midpoint between its widest and narrowest command."""
    w = np.asarray(widths, float)
    if len(w) < 2 or np.ptp(w) < 1e-6:
        return []
    closed = w < 0.5 * (w.max() + w.min())
    out = []
    for i in range(1, len(w)):
        if closed[i] and not closed[i - 1]:
            out.append((i, "grasp"))
        elif closed[i - 1] and not closed[i]:
            out.append((i, "release"))
    return out


def _transform(pose) -> RigidTransform:
    return RigidTransform(RotationMatrix(quat.to_matrix(quat.normalize(pose[3:7]))), pose[:3])


def _pose(X: RigidTransform) -> np.ndarray:
    return np.concatenate([X.translation(), X.rotation().ToQuaternion().wxyz()])


def _slerp(q0, q1, s: float) -> np.ndarray:
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    d = min(1.0, float(np.dot(q0, q1)))
    theta = np.arccos(d)
    if theta < 1e-9:
        return q0
    return (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)


def rigid_path(
    t: np.ndarray,
    poses: np.ndarray,
    widths: np.ndarray,
    source_targets: list,
    new_targets: list,
    *,
    interp_s: float = 0.25,
    fps: float | None = None,
) -> dict:
    """MimicGen's per-segment rigid transport of a hand path.

    The path is cut at the grasp and release events (:func:`gripper_events`). The valve
    a segment acts on is the one whose source grasp is nearest the hand at the segment's
    grasp: a segment ending at a grasp and the one starting there are that grasp's, a
    segment after a release belongs to the next grasp (the last one to the last grasp).
    Each segment is moved by ``X_new X_source^-1`` of its valve's grasps. Between two
    segments a linear interpolation (positions linear, orientations slerp) of
    ``round(interp_s * fps)`` samples is inserted, from the last moved pose of the one to
    the first of the next, the gripper command held; what follows is shifted by its
    length (the path gets longer, as MimicGen's generated demonstrations do).

    Args:
        t, poses, widths: the recorded hand target (``(N,)``, ``(N, 7)``, ``(N,)``).
        source_targets, new_targets: per valve, the grasp ``RigidTransform`` in the
            source and the new layout (local world).
        interp_s: the interpolation's length (s), >= 0.
        fps: the samples' rate (default: from ``t``).

    Returns:
        ``{"t", "poses", "widths"}`` of the moved path, ``"segments"``: per segment
        ``[first index, end index, valve]`` (source samples), ``"inserted_s"``: the
        time added.

    Raises:
        TransportError: the gripper command has no grasp event.
    """
    t = np.asarray(t, float)
    poses = np.asarray(poses, float)
    widths = np.asarray(widths, float)
    events = gripper_events(widths)
    grasps = [i for i, kind in events if kind == "grasp"]
    if not grasps:
        raise TransportError(
            "the episode's gripper command never closes: no grasp event to cut the rigid "
            "baseline's segments at"
        )
    src_p = np.array([X.translation() for X in source_targets])
    grasp_valve = {i: int(np.argmin(np.linalg.norm(src_p - poses[i, :3], axis=1))) for i in grasps}
    cuts = [0] + [i for i, _ in events] + [len(t)]
    segments = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b <= a:
            continue
        # The segment's grasp: the one it starts at, else the next one, else the last.
        if a in grasp_valve:
            g = a
        else:
            later = [i for i in grasps if i >= b]
            g = later[0] if later else grasps[-1]
        segments.append([a, b, grasp_valve[g]])
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(t)))
    n_interp = int(round(max(0.0, interp_s) * fps))
    dt = 1.0 / fps
    out_t, out_p, out_w = [], [], []
    shift = 0.0
    prev = None
    for a, b, v in segments:
        T = new_targets[v].multiply(source_targets[v].inverse())
        moved = np.array([_pose(T.multiply(_transform(poses[i]))) for i in range(a, b)])
        if prev is not None and n_interp > 0:
            last_p, last_t, last_w = prev
            for j in range(1, n_interp + 1):
                s = j / (n_interp + 1)
                p = (1 - s) * last_p[:3] + s * moved[0, :3]
                q = _slerp(last_p[3:7], moved[0, 3:7], s)
                out_p.append(np.concatenate([p, q]))
                out_t.append(last_t + j * dt)
                out_w.append(last_w)
            shift += n_interp * dt
        for k, i in enumerate(range(a, b)):
            out_p.append(moved[k])
            out_t.append(t[i] + shift)
            out_w.append(widths[i])
        prev = (moved[-1], t[b - 1] + shift, widths[b - 1])
    return {
        "t": np.array(out_t),
        "poses": np.array(out_p),
        "widths": np.array(out_w),
        "segments": segments,
        "inserted_s": shift,
    }


# ----- execution ------------------------------------------------------------------------


def _max_accel(t: np.ndarray, x: np.ndarray) -> float:
    """The largest norm of the second difference of ``x`` sampled at ``t`` (m/s^2)."""
    if len(t) < 3:
        return 0.0
    v = np.diff(x, axis=0) / np.diff(t)[:, None]
    tm = 0.5 * (t[1:] + t[:-1])
    a = np.diff(v, axis=0) / np.diff(tm)[:, None]
    return float(np.linalg.norm(a, axis=1).max())


def target_accel(trajectory, t_end: float, rate_hz: float = 100.0) -> float:
    """The largest linear acceleration of a hand target (m/s^2): its velocity sampled at
    ``rate_hz`` and differenced once."""
    ts = np.arange(0.0, t_end, 1.0 / rate_hz)
    buf = np.zeros(14)
    v = np.empty((len(ts), 3))
    for i, s in enumerate(ts):
        trajectory.target(float(s), buf)
        v[i] = buf[10:13]
    if len(ts) < 2:
        return 0.0
    return float((np.linalg.norm(np.diff(v, axis=0), axis=1) * rate_hz).max())


def run_config(src: SourceEpisode):
    """The experiment config a transported run uses: the recording's, with the playback
    in the operator's place (no plan, nothing cached, plotted or recorded by the trial
    itself, both sides in one process)."""
    config = copy.deepcopy(src.config)
    config.operator.kind = "ideal"
    config.output = OutputConfig(use_cache=False, plots=False)
    config.record = RecordConfig()
    config.run.parallel_sides = False
    return config


def run_transported(
    src: SourceEpisode,
    layout: Layout,
    trajectory,
    t_done: float,
    *,
    extensions=(),
    progress=None,
):
    """Executes a transported hand path on the rebuilt trial in ``layout`` (the nominal
    scene with its block there, perturbed by the episode's trial as it was): a
    direct-mapping bilateral run, the local hand played back from
    ``trajectory``, the remote robot turning the new layout's valves.

    Returns:
        ``(metrics, logs)`` of :func:`~drake_teleop.tasks.valve.trial.run_trial`, with
        ``max_ee_accel`` (the remote end effector's largest linear acceleration, m/s^2,
        from its logged positions).
    """
    config = run_config(src)

    operator_factory = playback_operator_factory(trajectory, t_done)
    scene = apply_layout(src.nominal, layout)
    metrics, _, logs = run_trial(
        scene,
        "direct",
        src.trial,
        config,
        robots=src.robots,
        mapping=valve_fits.direct_mapping(scene),
        fit_info={},
        t_max=t_done,
        progress=progress,
        operator_factory=operator_factory,
        extensions=extensions,
    )
    metrics["max_ee_accel"] = _max_accel(logs["remote_ee_pose_t"], logs["remote_ee_pose"][:, :3])
    return metrics, logs
