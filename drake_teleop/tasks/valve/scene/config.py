"""The valve scene's schema: typed configs of its two sides and the task, and its error.

Configs are plain dataclasses of floats and lists, loadable with
``pydrake.common.yaml.yaml_load_typed`` (:func:`~drake_teleop.tasks.valve.scene.load_scene`
loads and checks them). Frames (Drake monogram notation): ``W`` a side's world, ``B`` its
robot's base, ``K`` its block, ``V`` a valve (``z`` the valve axis, pointing out of the
block; the handle bar along ``x`` at angle 0), ``G`` the end-effector (tool centre point)
frame at a grasp.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

from drake_teleop.common.errors import InputError
from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.world.valve_model import ValveParams

__all__ = [
    "FIT_POINTS",
    "SceneError",
    "SceneEventConfig",
    "ValvePoseConfig",
    "ValveSceneConfig",
    "ValveSideConfig",
    "ViaPointConfig",
]


class SceneError(InputError):
    """A valve scene (config or file) is malformed or out of the robot's reach."""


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

    def transform(self):
        """``X_KV'``, the mount (without the handle's turn ``handle_deg``)."""
        return PoseConfig(self.xyz, self.rpy_deg).transform()


@dataclass
class ValveSideConfig:
    """One side of the experiment.

    Attributes:
        base: ``X_WB``, the robot base in this side's world.
        block: ``X_WK``, the block's centre in the world.
        block_size: the block's box dimensions (m).
        valves: ``X_KV`` for each valve, relative to the block.
    """

    base: PoseConfig = field(default_factory=PoseConfig)
    block: PoseConfig = field(default_factory=PoseConfig)
    block_size: list[float] = field(default_factory=lambda: [0.16, 0.5, 0.34])
    valves: list[ValvePoseConfig] = field(default_factory=list)


@dataclass
class ViaPointConfig:
    """A point the mapping carries from ``local`` to ``remote`` with no orientation
    constraint (the paper's Discussion: via-points "between two objects").

    Attributes:
        local, remote: the point in each side's world frame (m).
        after_valve: the scripted operator passes through ``local`` after retreating from
            this valve (an index into ``valves``), before the next valve's pre-grasp.
    """

    local: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.4])
    remote: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.4])
    after_valve: int = 0


@dataclass
class SceneEventConfig:
    """A side's valve block is displaced during the task, valves riding on it.

    Attributes:
        time_s: when the move starts (simulated time).
        side: ``"local"`` or ``"remote"``.
        duration_s: the move takes this long (minimum-jerk profile).
        block: the displacement relative to the block's pose at ``time_s`` (in the block's
            frame then): ``xyz`` with z = 0 and ``rpy_deg`` with roll = pitch = 0 (the
            block moves in its horizontal plane).
    """

    time_s: float = 0.0
    side: str = "remote"
    duration_s: float = 1.0
    block: PoseConfig = field(default_factory=PoseConfig)


#: How each valve enters the fit (``ValveSceneConfig.fit_points``): its grasp pose only
#: (the paper's ``N_s = 1``), or three oriented points: the grasp on the axis and the two
#: ends of the handle bar at angle 0, all with the grasp's orientation (the Discussion's
#: "more feature points").
FIT_POINTS = ("grasp", "axis_and_handle_ends")


@dataclass
class ValveSceneConfig:
    """The two sides and the task.

    Attributes:
        name: scene name (shown in summaries).
        local: the operator's side.
        remote: the side the remote robot works on.
        turn_deg: how far the operator turns each valve (about its +z axis).
        pregrasp_distance: stand-off along the valve axis before approaching (m).
        valve: the valves' size, dynamics and friction
            (``drake_teleop.world.valve_model.ValveParams``; its ``handle_height`` is where
            the fingers close).
        via_points: orientation-free points added to the fit (and to the operator's path).
        fit_points: one of :data:`FIT_POINTS`: which points describe each valve in the fit.
        events: blocks that move during the task (:class:`SceneEventConfig`); a side's
            block with events is simulated as a body with prescribed motion, the others
            stay welded.
    """

    name: str = "custom"
    local: ValveSideConfig = field(default_factory=ValveSideConfig)
    remote: ValveSideConfig = field(default_factory=ValveSideConfig)
    turn_deg: float = 90.0
    pregrasp_distance: float = 0.10
    valve: ValveParams = field(default_factory=ValveParams)
    via_points: list[ViaPointConfig] = field(default_factory=list)
    fit_points: str = "grasp"
    events: list[SceneEventConfig] = field(default_factory=list)
