"""The valve-turning scene of the paper's Section VII: configs, grasp poses, mappings, script.

Each side (local, remote) has a Panda and a block carrying four valves; the valves stand
at different poses on the two sides. The mapping is fitted local -> remote on the four
grasp poses (one per valve, ``N_s = 1``). The scripted operator sees only the local side:
for each valve it moves to a pre-grasp pose, approaches, closes the gripper on the
handle, turns the valve by ``turn_deg`` about its axis in a few steps, opens and retreats.

Frames (Drake monogram notation): ``W`` a side's world, ``B`` its Panda base, ``K`` its
block, ``V`` a valve (``z`` the valve axis, pointing out of the block; the handle bar along
``x`` at angle 0), ``G`` the end-effector (tool centre point) frame at a grasp.

Configs are plain dataclasses of floats and lists, loadable with
``pydrake.common.yaml.yaml_load_typed``; the shipped scenes are in ``scenes/*.yaml``.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
import copy
import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import Poses
from drake_teleop.models import ValveParams, valve_grasp_pose
from drake_teleop.systems.operator import GRIPPER_OPEN_WIDTH

SCENE_DIR = Path(__file__).with_name("scenes")

#: Methods the experiment compares: the paper's two mappings and its baseline.
METHODS = ("iterative", "nn", "direct")

#: The Panda's comfortable workspace (base frame): where grasp points must lie.
COMFORT_X = (0.30, 0.70)
COMFORT_Z = (0.15, 0.65)
COMFORT_Y = (-0.40, 0.40)


#: Half-diagonal of the Panda hand's body (0.06 x 0.2 m) about the tool axis (m).
HAND_SWEEP_RADIUS = 0.105


class SceneError(ValueError):
    """A valve scene (config or file) is malformed or out of the robot's reach."""


@dataclass
class PoseConfig:
    """A pose: position ``xyz`` (m) and roll-pitch-yaw ``rpy_deg`` (degrees, Drake's
    extrinsic X-Y-Z convention, as ``RollPitchYaw``)."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class ValvePoseConfig:
    """A valve's mounting pose on its block and the handle's zero angle.

    Attributes:
        xyz, rpy_deg: ``X_KV'``, the mount (as :class:`PoseConfig`); its z is the valve axis.
        handle_deg: rotation of the valve frame about its own axis: ``X_KV = X_KV' Rz``.
            It sets where the handle bar points at angle 0 (and so which wrist angle the
            grasp and the turn need).
    """

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    handle_deg: float = 0.0


@dataclass
class ValveSideConfig:
    """One side of the experiment.

    Attributes:
        base: ``X_WB``, the Panda base in this side's world.
        block: ``X_WK``, the block's centre in the world.
        block_size: the block's box dimensions (m).
        valves: ``X_KV`` for each valve, relative to the block.
    """

    base: PoseConfig = field(default_factory=PoseConfig)
    block: PoseConfig = field(default_factory=PoseConfig)
    block_size: list[float] = field(default_factory=lambda: [0.16, 0.5, 0.34])
    valves: list[ValvePoseConfig] = field(default_factory=list)


@dataclass
class ValveSceneConfig:
    """The two sides and the task.

    Attributes:
        name: scene name (shown in summaries).
        local: the operator's side.
        remote: the side the remote robot works on.
        turn_deg: how far the operator turns each valve (about its +z axis).
        pregrasp_distance: stand-off along the valve axis before approaching (m).
        valve: the valves' size, dynamics and friction (``drake_teleop.models.ValveParams``;
            its ``handle_height`` is where the fingers close).
    """

    name: str = "custom"
    local: ValveSideConfig = field(default_factory=ValveSideConfig)
    remote: ValveSideConfig = field(default_factory=ValveSideConfig)
    turn_deg: float = 90.0
    pregrasp_distance: float = 0.10
    valve: ValveParams = field(default_factory=ValveParams)


# ----------------------------------------------------------------------------------------
# Loading and checks


def scene_names() -> list[str]:
    """Names of the scenes shipped with the package."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))


def load_scene(name_or_file: str | os.PathLike = "default") -> ValveSceneConfig:
    """Load a shipped scene by name or a YAML file by path, and check it.

    Raises:
        SceneError: unknown name, unreadable file, wrong schema, or a bad scene.
    """
    from pydrake.common.yaml import yaml_load_typed

    s = str(name_or_file)
    path = Path(s)
    if not path.suffix and not path.exists():
        path = SCENE_DIR / f"{s}.yaml"
        if not path.is_file():
            raise SceneError(
                f"unknown valve scene {s!r}; shipped scenes: {scene_names()} "
                "(or give a path to a YAML file)"
            )
    if not path.is_file():
        raise SceneError(f"no valve scene file at {path}")
    try:
        scene = yaml_load_typed(schema=ValveSceneConfig, filename=str(path))
    except Exception as e:  # Drake raises RuntimeError for schema mismatches.
        raise SceneError(f"{path} is not a valid valve scene: {e}") from e
    check_scene(scene)
    return scene


def save_scene(scene: ValveSceneConfig, path, *, overwrite: bool = False) -> Path:
    """Write ``scene`` as YAML (refuses to replace an existing file unless ``overwrite``)."""
    from pydrake.common.yaml import yaml_dump_typed

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    path.write_text(yaml_dump_typed(scene))
    return path


def _check_pose(p: PoseConfig, what: str) -> None:
    for name in ("xyz", "rpy_deg"):
        v = np.asarray(getattr(p, name), dtype=float)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise SceneError(f"{what}.{name} must be 3 finite numbers; got {getattr(p, name)}")


def check_scene(scene: ValveSceneConfig) -> None:
    """Reject a scene the experiment cannot run, naming the problem.

    Both sides must have the same number (>= 2) of valves, finite poses, valves far enough
    apart that the hand turning one clears the others' handles, and every grasp point
    inside the Panda's comfortable workspace (:data:`COMFORT_X` etc., base frame).
    """
    if not np.isfinite([scene.turn_deg, scene.pregrasp_distance]).all():
        raise SceneError("turn_deg and pregrasp_distance must be finite")
    try:
        scene.valve.validate()
    except ValueError as e:
        raise SceneError(f"valve: {e}") from None
    if not 0 < abs(scene.turn_deg) <= 180:
        raise SceneError(f"turn_deg must be in (0, 180] in magnitude; got {scene.turn_deg}")
    if not 0.02 < scene.pregrasp_distance < 0.4:
        raise SceneError(
            f"pregrasp_distance must be in (0.02, 0.4) m; got {scene.pregrasp_distance}"
        )
    n = {side: len(getattr(scene, side).valves) for side in ("local", "remote")}
    if n["local"] != n["remote"] or n["local"] < 2:
        raise SceneError(f"both sides need the same number (>= 2) of valves; got {n}")
    for side in ("local", "remote"):
        sc = getattr(scene, side)
        _check_pose(sc.base, f"{side}.base")
        _check_pose(sc.block, f"{side}.block")
        size = np.asarray(sc.block_size, dtype=float)
        if size.shape != (3,) or not (size > 0).all():
            raise SceneError(f"{side}.block_size must be 3 positive numbers; got {sc.block_size}")
        for i, v in enumerate(sc.valves):
            _check_pose(v, f"{side}.valves[{i}]")
            if not np.isfinite(v.handle_deg):
                raise SceneError(f"{side}.valves[{i}].handle_deg must be finite")
        origins = np.array([X.translation() for X in valve_transforms(scene, side)])
        # The hand turning one valve sweeps a circle of the hand's half-diagonal; a
        # neighbour's handle inside it gets knocked back (seen in simulation).
        gap = HAND_SWEEP_RADIUS + 0.5 * scene.valve.handle_length + 0.025
        for i in range(len(origins)):
            for j in range(i):
                d = np.linalg.norm(origins[i] - origins[j])
                if d < gap:
                    raise SceneError(
                        f"{side} valves {j} and {i} are {d:.3f} m apart; the hand turning one "
                        f"({HAND_SWEEP_RADIUS} m sweep radius) would hit the other's handle "
                        f"({scene.valve.handle_length} m long): they need {gap:.3f} m"
                    )
        X_WB = to_transform(sc.base)
        for i, X_WG in enumerate(grasp_transforms(scene, side)):
            p_BG = X_WB.inverse().multiply(X_WG).translation()
            for k, (lo, hi) in enumerate((COMFORT_X, COMFORT_Y, COMFORT_Z)):
                if not lo <= p_BG[k] <= hi:
                    raise SceneError(
                        f"{side} valve {i}: grasp point {np.round(p_BG, 3).tolist()} (base "
                        f"frame) is outside the Panda's comfortable workspace "
                        f"x {COMFORT_X}, y {COMFORT_Y}, z {COMFORT_Z}"
                    )


# ----------------------------------------------------------------------------------------
# Geometry


def to_transform(p: PoseConfig):
    """``PoseConfig`` -> ``RigidTransform``."""
    from pydrake.math import RigidTransform, RollPitchYaw

    return RigidTransform(
        RollPitchYaw(np.deg2rad(np.asarray(p.rpy_deg, dtype=float))), np.asarray(p.xyz, dtype=float)
    )


def valve_transforms(scene: ValveSceneConfig, side: str) -> list:
    """``X_WV`` for each valve on ``side``."""
    sc = _side(scene, side)
    from pydrake.math import RigidTransform, RotationMatrix

    X_WK = to_transform(sc.block)
    return [
        X_WK.multiply(to_transform(v)).multiply(
            RigidTransform(RotationMatrix.MakeZRotation(np.deg2rad(v.handle_deg)), np.zeros(3))
        )
        for v in sc.valves
    ]


def _side(scene: ValveSceneConfig, side: str) -> ValveSideConfig:
    if side not in ("local", "remote"):
        raise ValueError(f"side must be 'local' or 'remote', got {side!r}")
    return getattr(scene, side)


def grasp_transforms(scene: ValveSceneConfig, side: str, angle_rad: float = 0.0) -> list:
    """``X_WG`` of the grasp of each valve on ``side`` (handle at ``angle_rad``).

    The tool centre point on the valve axis at the bar's centre, the tool pointing into the
    valve and the fingers closing across the bar (``drake_teleop.models.valve_grasp_pose``).
    """
    return [
        valve_grasp_pose(X_WV, scene.valve, angle_rad) for X_WV in valve_transforms(scene, side)
    ]


def transforms_to_poses(transforms) -> Poses:
    """A list of ``RigidTransform`` -> ``Poses`` (positions, wxyz quaternions)."""
    p = np.array([X.translation() for X in transforms])
    q = np.array([X.rotation().ToQuaternion().wxyz() for X in transforms])
    return Poses(p, quat.normalize(q))


def grasp_poses(scene: ValveSceneConfig) -> tuple[Poses, Poses]:
    """The mapping's fit data: local and remote grasp poses, one per valve (``N_s = 1``)."""
    return (
        transforms_to_poses(grasp_transforms(scene, "local")),
        transforms_to_poses(grasp_transforms(scene, "remote")),
    )


def base_transform(scene: ValveSceneConfig):
    """``X_WrWl``: the rigid transform from local world to remote world that keeps the
    end effector's pose relative to its robot base (the direct mapping)."""
    return to_transform(scene.remote.base).multiply(to_transform(scene.local.base).inverse())


# ----------------------------------------------------------------------------------------
# Trials: what changes between the runs of a study


@dataclass
class TrialParams:
    """What one trial varies, as a real study's repetitions would.

    Attributes:
        seed: the seed the trial was drawn from.
        position_noise_m: std of the per-valve position perturbation (both sides).
        angle_noise_deg: std of the per-valve orientation perturbation (both sides).
        operator_stiffness_scale: multiplies the scripted operator's hand stiffness.
        operator_speed_scale: multiplies the operator's speed (divides move durations).
        valve_friction_scale: multiplies the valves' friction torque.
    """

    seed: int = 0
    position_noise_m: float = 0.0
    angle_noise_deg: float = 0.0
    operator_stiffness_scale: float = 1.0
    operator_speed_scale: float = 1.0
    valve_friction_scale: float = 1.0


def sample_trials(n: int, seed: int = 0, *, nominal_first: bool = False) -> list[TrialParams]:
    """``n`` trials drawn reproducibly from ``seed``.

    Valve poses move by a few millimetres / degrees (a re-placed block, a re-calibrated
    camera), the operator is stiffer or softer and faster or slower by up to ~20-25%, and
    the valves' friction varies by up to ~30%.
    """
    if n < 1:
        raise ValueError(f"need at least one trial, got {n}")
    rng = np.random.default_rng(seed)
    trials = []
    for k in range(n):
        if nominal_first and k == 0:
            trials.append(TrialParams(seed=seed))
            continue
        trials.append(
            TrialParams(
                seed=int(rng.integers(2**31)),
                position_noise_m=0.004,
                angle_noise_deg=3.0,
                operator_stiffness_scale=float(rng.uniform(0.8, 1.25)),
                operator_speed_scale=float(rng.uniform(0.8, 1.2)),
                valve_friction_scale=float(rng.uniform(0.7, 1.3)),
            )
        )
    return trials


def perturb_scene(scene: ValveSceneConfig, trial: TrialParams) -> ValveSceneConfig:
    """A copy of ``scene`` with each valve's pose perturbed as ``trial`` says."""
    out = copy.deepcopy(scene)
    if trial.position_noise_m == 0 and trial.angle_noise_deg == 0:
        return out
    rng = np.random.default_rng(trial.seed)
    for side in ("local", "remote"):
        for v in _side(out, side).valves:
            v.xyz = (np.asarray(v.xyz) + rng.normal(0, trial.position_noise_m, 3)).tolist()
            v.rpy_deg = (np.asarray(v.rpy_deg) + rng.normal(0, trial.angle_noise_deg, 3)).tolist()
    return out


# ----------------------------------------------------------------------------------------
# Mappings


def scene_hash(scene: ValveSceneConfig, settings: dict) -> str:
    """A short stable hash of a scene and fit settings (the NN cache key)."""
    blob = json.dumps(
        {"scene": dataclasses.asdict(scene), "settings": settings}, sort_keys=True, default=float
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def default_cache_dir() -> Path:
    """Where trained NN mappings are cached: ``$DRAKE_TELEOP_CACHE`` or
    ``~/.cache/drake_teleop/mappings``."""
    env = os.environ.get("DRAKE_TELEOP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "drake_teleop" / "mappings"


#: Fit settings per method (the paper's parameters; ``N_s = 1``).
ITERATIVE_SETTINGS = dict(
    mu=0.6,
    beta_position=0.95,
    beta_orientation=0.9,
    position_tolerance=1e-3,
    orientation_tolerance=0.025,
)
NN_SETTINGS = dict(position_tolerance=1e-3, orientation_tolerance=0.025, seed=0, max_seconds=120.0)


def direct_mapping(scene: ValveSceneConfig):
    """The baseline: the fixed rigid transform between the two robot bases."""
    from drake_teleop.mappings import DirectMapping

    X = base_transform(scene)
    return DirectMapping(X.rotation().ToQuaternion().wxyz(), X.translation())


def fit_mapping(
    method: str,
    scene: ValveSceneConfig,
    *,
    cache_dir: Path | None = None,
    nn_settings: dict | None = None,
    progress: bool = False,
):
    """The local -> remote mapping ``method`` uses in ``scene``.

    Args:
        method: ``"iterative"``, ``"nn"`` or ``"direct"``.
        scene: the (possibly perturbed) scene; the fit data are its grasp poses.
        cache_dir: where NN mappings are cached (default :func:`default_cache_dir`); a
            cached file is only read, never replaced, and its hash key makes a different
            scene or setting train anew. Pass ``cache_dir=False`` to skip the cache.
        nn_settings: overrides of :data:`NN_SETTINGS`.
        progress: show the NN training progress bar.

    Returns:
        ``(mapping, info)`` where ``info`` says ``{"cached": bool, "path": str | None}``.
    """
    if method == "direct":
        return direct_mapping(scene), {"cached": False, "path": None}
    local, remote = grasp_poses(scene)
    if method == "iterative":
        from drake_teleop.mappings import IterativeMapping

        return IterativeMapping.fit(local, remote, **ITERATIVE_SETTINGS), {
            "cached": False,
            "path": None,
        }
    if method != "nn":
        raise ValueError(f"unknown method {method!r}; choose from {METHODS}")
    from drake_teleop.mappings import FlowMapping, load_mapping

    settings = {**NN_SETTINGS, **(nn_settings or {})}
    path = None
    if cache_dir is not False:
        cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        path = cache_dir / f"flow_{scene_hash(scene, settings)}.npz"
        if path.is_file():
            m = load_mapping(path)
            if isinstance(m, FlowMapping):
                return m, {"cached": True, "path": str(path)}
    m = FlowMapping.fit(local, remote, progress=progress, **settings)
    if path is not None and not path.exists():
        try:
            m.save(path)
        except OSError:
            path = None  # An unwritable cache only costs the next run a retraining.
    return m, {"cached": False, "path": None if path is None else str(path)}


# ----------------------------------------------------------------------------------------
# The operator's script


@dataclass
class SubGoal:
    """One step of the operator's plan: bring the local end effector to ``X_WE``.

    Attributes:
        X_WE: target pose of the local end effector (a ``RigidTransform``).
        gripper_closed: the gripper command during and after this step.
        duration_s: nominal time of the (minimum-jerk) move to the target.
        position_tolerance_m, angle_tolerance_rad: "arrived" thresholds.
        timeout_s: give up waiting for arrival after this long and move on.
        hold_s: time to stay once arrived (e.g. for the fingers to settle on the handle).
        valve: index of the valve this step works on.
        label: ``"pregrasp"``, ``"approach"``, ``"close"``, ``"turn"``, ``"open"``,
            ``"retreat"`` or ``"home"``.
    """

    X_WE: object
    gripper_closed: bool
    duration_s: float
    position_tolerance_m: float
    angle_tolerance_rad: float
    timeout_s: float
    hold_s: float
    valve: int
    label: str


@dataclass
class OperatorConfig:
    """Timing and tolerances of the scripted operator (scaled by a trial's speed).

    Attributes:
        transfer_s: move from one valve's retreat to the next pre-grasp.
        approach_s: pre-grasp -> grasp (and grasp -> retreat).
        turn_steps: how many waypoints the turn is split into.
        turn_step_s: time of each turn waypoint.
        grip_s: time the gripper is given to close or open.
        position_tolerance_m, angle_tolerance_rad: arrival thresholds (free moves).
        grasp_position_tolerance_m: tighter threshold before closing on the handle.
        turn_angle_tolerance_rad: tighter angle threshold at the end of the turn (the
            operator checks the valve reached its mark before letting go).
        settle_s: how long the operator holds the valve at its mark before opening.
        timeout_factor: a step times out after ``timeout_factor * duration + 1 s``.
    """

    transfer_s: float = 2.0
    approach_s: float = 1.2
    turn_steps: int = 3
    turn_step_s: float = 1.0
    grip_s: float = 0.6
    position_tolerance_m: float = 0.02
    angle_tolerance_rad: float = 0.15
    grasp_position_tolerance_m: float = 0.008
    turn_angle_tolerance_rad: float = 0.02
    settle_s: float = 0.4
    timeout_factor: float = 2.0


def task_script(
    targets_X_WG: list,
    scene: ValveSceneConfig,
    *,
    operator: OperatorConfig | None = None,
    speed_scale: float = 1.0,
    valves: list[int] | None = None,
    home_X_WE=None,
) -> list[SubGoal]:
    """The closed-loop plan that turns each valve by ``scene.turn_deg``.

    Args:
        targets_X_WG: the grasp poses the operator aims at, in the LOCAL world (for the
            mapping methods the local valves' grasps; for the direct baseline the remote
            grasps carried back through the base transform).
        scene: for ``turn_deg`` and ``pregrasp_distance``.
        operator: timings and tolerances.
        speed_scale: > 1 is a faster operator.
        valves: which valves, in order (default all).
        home_X_WE: if given, the script ends by returning there.
    """
    from pydrake.math import RigidTransform, RotationMatrix

    op = operator or OperatorConfig()
    if speed_scale <= 0:
        raise ValueError(f"speed_scale must be positive, got {speed_scale}")
    order = list(range(len(targets_X_WG))) if valves is None else list(valves)
    for i in order:
        if not 0 <= i < len(targets_X_WG):
            raise ValueError(f"valve index {i} out of range 0..{len(targets_X_WG) - 1}")
    s = 1.0 / speed_scale
    turn = np.deg2rad(scene.turn_deg)
    goals: list[SubGoal] = []

    def add(X, closed, dur, label, i, tol=None, hold=0.0, angle_tol=None):
        goals.append(
            SubGoal(
                X,
                closed,
                dur * s,
                tol or op.position_tolerance_m,
                angle_tol or op.angle_tolerance_rad,
                op.timeout_factor * dur * s + 1.0,
                hold * s,
                i,
                label,
            )
        )

    for i in order:
        X_WG = targets_X_WG[i]
        # G's z points into the valve, so backing off is along -z of G.
        X_pre = X_WG.multiply(RigidTransform([0.0, 0.0, -scene.pregrasp_distance]))
        add(X_pre, False, op.transfer_s, "pregrasp", i)
        add(X_WG, False, op.approach_s, "approach", i, tol=op.grasp_position_tolerance_m)
        add(X_WG, True, op.grip_s, "close", i, hold=op.grip_s)
        X_turned = X_WG
        for k in range(1, op.turn_steps + 1):
            # The turn is about the valve axis, i.e. G's z axis through the grasp point;
            # turning the valve by +a about V's z turns G by -a about its own z.
            R = RotationMatrix.MakeZRotation(-turn * k / op.turn_steps)
            X_turned = X_WG.multiply(RigidTransform(R, np.zeros(3)))
            last = k == op.turn_steps
            add(
                X_turned,
                True,
                op.turn_step_s,
                "turn",
                i,
                angle_tol=op.turn_angle_tolerance_rad if last else None,
                hold=op.settle_s if last else 0.0,
            )
        add(X_turned, False, op.grip_s, "open", i, hold=op.grip_s)
        add(
            X_turned.multiply(RigidTransform([0.0, 0.0, -scene.pregrasp_distance])),
            False,
            op.approach_s,
            "retreat",
            i,
        )
    if home_X_WE is not None:
        add(home_X_WE, False, op.transfer_s, "home", -1)
    return goals


def operator_targets(method: str, scene: ValveSceneConfig) -> list:
    """The grasp poses the operator aims at, in the local world, for ``method``.

    With a learned mapping the operator sees the local valves and grasps them. With the
    direct baseline the local valves are removed and the operator, watching the remote
    side, aims where the remote valves are relative to the remote robot's base.
    """
    if method == "direct":
        X_lr = base_transform(scene).inverse()
        return [X_lr.multiply(X) for X in grasp_transforms(scene, "remote")]
    return grasp_transforms(scene, "local")


def cube_grid(center, half_size: float = 0.2, n: int = 5) -> np.ndarray:
    """Points on the edges of a cube grid (``n`` per side): the local grid of Fig. 6.

    Returns:
        ``(L, K, 3)``: ``L`` grid lines of ``K`` points each.
    """
    c = np.asarray(center, dtype=float)
    t = np.linspace(-half_size, half_size, n)
    s = np.linspace(-half_size, half_size, 4 * n)
    lines = []
    for a in range(3):
        b, d = [k for k in range(3) if k != a]
        for u in t:
            for w in t:
                pts = np.zeros((len(s), 3))
                pts[:, a] = s
                pts[:, b] = u
                pts[:, d] = w
                lines.append(pts + c)
    return np.array(lines)


#: Gripper commands: open (4 mm short of the fingers' joint limits, where SAP steps cost
#: twice as much; see ``GRIPPER_OPEN_WIDTH``), and closed (the PD squeezes the handle).
GRIPPER_OPEN_M = GRIPPER_OPEN_WIDTH
GRIPPER_CLOSED_M = 0.0


def to_waypoints(goals: list[SubGoal]) -> list:
    """The plan as :class:`drake_teleop.systems.Waypoint` s for the ``ScriptedOperator``."""
    from drake_teleop.systems.operator import Waypoint

    return [
        Waypoint(
            pose=g.X_WE,
            duration_s=g.duration_s,
            gripper_width=GRIPPER_CLOSED_M if g.gripper_closed else GRIPPER_OPEN_M,
            position_tolerance=g.position_tolerance_m,
            angle_tolerance=g.angle_tolerance_rad,
            timeout_s=g.timeout_s,
            hold_s=g.hold_s,
        )
        for g in goals
    ]
