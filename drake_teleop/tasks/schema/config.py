"""The task schema: typed dataclasses of a task file, loadable with Drake's ``yaml_load_typed``.

A task file describes a bilateral teleoperation task as data: the two sides (``local``, the
operator's; ``remote``, the robot's), each with its robot's base pose, its objects and the
named frames on them; then, shared by the two sides, the scripted operator's ``plan``, the
``success`` predicates and the ``events`` (objects moved during the task). The mapping is
fitted on the pairs of frames named on both sides.

Frames (Drake monogram notation): ``W`` a side's world, ``B`` its robot's base, ``O`` an
object's frame, ``P`` its parent object's frame, ``F`` a named frame, ``E`` the end effector
(tool centre point). Poses are :class:`~drake_teleop.common.pose_config.PoseConfig`: metres
and roll-pitch-yaw in degrees.

Fields a step, a model or a predicate does not use are left out (``None``); the checks
(:func:`drake_teleop.tasks.schema.checks.check_task`) refuse a field given where it has no
meaning, naming it.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

from drake_teleop.common.errors import InputError
from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.world.valve_model import ValveParams

__all__ = [
    "EVENT_SIDES",
    "MODEL_KINDS",
    "OBJECT_KINDS",
    "STEP_KINDS",
    "SUCCESS_CHECKS",
    "EventConfig",
    "FrameConfig",
    "ModelConfig",
    "ObjectConfig",
    "SideConfig",
    "StepConfig",
    "SuccessConfig",
    "TaskConfig",
    "TaskError",
    "VALVE_FIT_POINTS",
    "ValveTaskConfig",
    "valve_grasp_frame",
]


class TaskError(InputError):
    """A task file (or config) is malformed: one line naming the file and the field."""


#: ``ModelConfig.kind``: primitives, a model file, or the built-in articulated valve.
MODEL_KINDS = ("box", "cylinder", "sphere", "file", "valve")
#: ``ObjectConfig.kind``.
OBJECT_KINDS = ("welded", "free", "servoed")
#: ``StepConfig.step``.
STEP_KINDS = ("reach", "grasp", "lift", "carry", "place", "release", "turn", "via", "wait")
#: ``SuccessConfig.check``.
SUCCESS_CHECKS = ("at_frame", "turned", "upright", "not_dropped")
#: ``ValveTaskConfig.fit_points``: how each valve enters the fit.
VALVE_FIT_POINTS = ("grasp", "axis_and_handle_ends")
#: The two sides, as named in ``EventConfig.side`` and ``SuccessConfig.side``.
EVENT_SIDES = ("local", "remote")


def valve_grasp_frame(valve: str) -> str:
    """The name of the grasp frame every ``valve`` object carries: ``<valve>.grasp``."""
    return f"{valve}.grasp"


@dataclass
class ModelConfig:
    """What an object is made of: a primitive, a model file, or the built-in valve.

    Attributes:
        kind: one of :data:`MODEL_KINDS`: ``box``, ``cylinder``, ``sphere`` (a primitive
            with collision and visual geometry, its frame at its centre, a cylinder's axis
            along z), ``file`` (an SDFormat, URDF or OBJ model) or ``valve`` (the built-in
            valve: a hub and a handle bar on a revolute joint about the object's z axis,
            its base plate flush on the object's xy plane;
            :mod:`drake_teleop.world.valve_model`, sized and damped by the task's
            ``valve.params``). A valve object ``NAME`` carries the frame ``NAME.grasp``
            (:func:`valve_grasp_frame`): the end effector's pose pinching its handle, on the
            handle (it turns with it).
        size: for primitives only: a box's edge lengths ``[x, y, z]``, a cylinder's
            ``[radius, length]``, a sphere's ``[radius]`` (m).
        mass_kg: for primitives: the mass (kg; uniform density). Needed by a ``free``
            object; a welded one does not move and needs none.
        colour: for primitives: RGBA, each in [0, 1] (left out: the simulator's default).
        path: for ``file`` only: the model file (``.sdf``, ``.urdf`` or ``.obj``), a path
            relative to the task file's folder or a ``package://`` URL. Its collision and
            visual geometry are the file's; a ``free`` object's file must give every link
            an ``<inertial>`` with a mass (an OBJ's mass and inertia are Drake's: the
            mesh's volume at the density of water). ``pose`` places the model's frame
            (SDFormat's ``__model__``, a URDF's root link, an OBJ's body).
        handle_deg: for ``valve`` only: rotation of the valve's frame about its own axis
            (degrees): where the handle bar points at angle 0 (the bar lies along the
            turned frame's x), and so which wrist angle the grasp and the turn need.
    """

    kind: str = "box"
    size: list[float] | None = None
    mass_kg: float | None = None
    colour: list[float] | None = None
    path: str | None = None
    handle_deg: float | None = None


@dataclass
class ObjectConfig:
    """An object on one side.

    Attributes:
        name: unique on its side; the same name on both sides pairs the two objects (the
            remote objects may stand, be turned, or move differently from the local ones).
        model: what the object is (:class:`ModelConfig`).
        pose: ``X_WO``, or ``X_PO`` (relative to ``parent``'s frame) where a parent is
            given.
        parent: the name of another object on the same side (empty: the world); the
            object's pose is then relative to it, and a welded object rides on it.
        kind: one of :data:`OBJECT_KINDS`: ``welded`` (a fixture, fixed to its parent or
            the world), ``free`` (a floating body: graspable, standing where ``pose`` puts
            it) or ``servoed`` (moved along a prescribed path by the task's ``events``, as
            if by a stiff servo).
    """

    name: str = ""
    model: ModelConfig = field(default_factory=ModelConfig)
    pose: PoseConfig = field(default_factory=PoseConfig)
    parent: str = ""
    kind: str = "welded"


@dataclass
class FrameConfig:
    """A named frame on an object: a grasp frame, a place target, a valve's handle.

    Attributes:
        name: unique on its side. A frame named on both sides is a pair the mapping is
            fitted on (local frame -> remote frame), and a step or a predicate may aim at
            it.
        object: the object it is fixed to (on an articulated ``valve``, the handle: the
            frame turns with it).
        pose: ``X_OF``, in the object's frame (or in ``model_frame``'s). A grasp frame is
            the end effector's pose at the grasp: its z axis the approach direction
            (pointing into the object), the fingers closing along its y axis.
        model_frame: for an object of a ``file`` model only: a frame of the model file (a
            link, or an SDFormat ``<frame>``) that ``pose`` is relative to; left out: the
            object's frame.
    """

    name: str = ""
    object: str = ""
    pose: PoseConfig = field(default_factory=PoseConfig)
    model_frame: str | None = None


@dataclass
class SideConfig:
    """One side of the task (``local``: the operator's; ``remote``: the robot's).

    Attributes:
        base: ``X_WB``, the robot's base in this side's world.
        objects: the objects on this side (:class:`ObjectConfig`).
        frames: the named frames on them (:class:`FrameConfig`).
    """

    base: PoseConfig = field(default_factory=PoseConfig)
    objects: list[ObjectConfig] = field(default_factory=list)
    frames: list[FrameConfig] = field(default_factory=list)


@dataclass
class StepConfig:
    """One step of the scripted operator's plan, relative to the objects.

    The operator acts on the local side and aims at the local frames; the remote robot
    follows through the mapping (for the ``direct`` baseline the operator aims at the
    remote frames through the fixed base transform, so a step's frame must be named on
    both sides). The camera operator aims at the same steps. The operator starts at its
    robot's home pose and returns there after the last step.

    Attributes:
        step: one of :data:`STEP_KINDS`:

            - ``reach``: move the end effector to ``frame`` (then ``offset``), gripper as it
              is;
            - ``grasp``: close the gripper (on ``object``, the one held from then on);
            - ``lift``: raise the held object by ``height_m`` along the world's z;
            - ``carry``: move the held object's grasp to ``frame`` (then ``offset``);
            - ``place``: lower onto ``frame`` (then ``offset``) until in contact;
            - ``release``: open the gripper;
            - ``turn``: turn the valve ``object`` by ``degrees`` about its axis (the hand
              holding its handle);
            - ``via``: pass through a point: ``local`` (where the operator's hand goes)
              and ``remote`` (where the mapping must take it), no orientation constraint;
              both enter the fit;
            - ``wait``: hold still for ``duration_s``.
        frame: ``reach``, ``carry``, ``place``: the target frame's name.
        offset: ``reach``, ``carry``, ``place``: a translation in the target frame (m),
            e.g. ``[0, 0, -0.1]`` stands 10 cm back along a grasp frame's approach axis;
            left out: none.
        object: ``grasp``: the object grasped (optional); ``turn``: the valve turned.
        degrees: ``turn``: the angle (degrees, about the valve's +z axis).
        height_m: ``lift``: how far up (m).
        local, remote: ``via``: the point in each side's world frame (m).
        duration_s: ``wait``: how long (s).
    """

    step: str = ""
    frame: str | None = None
    offset: list[float] | None = None
    object: str | None = None
    degrees: float | None = None
    height_m: float | None = None
    local: list[float] | None = None
    remote: list[float] | None = None
    duration_s: float | None = None


@dataclass
class SuccessConfig:
    """A success predicate, checked at the end of the task (and logged over time).

    Attributes:
        check: one of :data:`SUCCESS_CHECKS`:

            - ``at_frame``: ``object``'s frame within ``distance_m`` and ``angle_deg`` of
              ``frame``;
            - ``turned``: the valve ``object`` turned at least ``at_least_deg``;
            - ``upright``: ``object``'s z axis within ``angle_deg`` of the world's z;
            - ``not_dropped``: no free object fell below its start (none left the table).
        side: which side it is checked on (default ``remote``: the robot's work counts).
        object: ``at_frame``, ``turned``, ``upright``: the object.
        frame: ``at_frame``: the target frame.
        distance_m: ``at_frame``: the largest distance (m).
        angle_deg: ``at_frame``, ``upright``: the largest angle (degrees).
        at_least_deg: ``turned``: the smallest angle (degrees).
    """

    check: str = ""
    side: str = "remote"
    object: str | None = None
    frame: str | None = None
    distance_m: float | None = None
    angle_deg: float | None = None
    at_least_deg: float | None = None


@dataclass
class EventConfig:
    """A servoed object moves during the task (its welded children ride on it).

    Attributes:
        time_s: when the move starts (the nominal plan's time; a trial's operator speed
            scales it).
        side: ``local`` or ``remote``.
        object: the object moved (its ``kind`` must be ``servoed``).
        duration_s: the move takes this long (a minimum-jerk profile).
        move: the displacement relative to the object's pose at ``time_s``, in the
            object's frame then.
    """

    time_s: float = 0.0
    side: str = "remote"
    object: str = ""
    duration_s: float = 1.0
    move: PoseConfig = field(default_factory=PoseConfig)


@dataclass
class ValveTaskConfig:
    """Settings of the valve runner with no general form.

    Attributes:
        params: the valves' size, dynamics and friction (one set for every ``valve``
            model; :class:`~drake_teleop.world.valve_model.ValveParams`).
        fit_points: how each valve enters the fit: ``grasp`` (its grasp frame only, the
            paper's ``N_s = 1``) or ``axis_and_handle_ends`` (the grasp and both ends of
            the handle bar, with the grasp's orientation).
    """

    params: ValveParams = field(default_factory=ValveParams)
    fit_points: str = "grasp"


@dataclass
class TaskConfig:
    """A task: the two sides, the plan, success and events.

    Attributes:
        name: the task's name (shown in summaries).
        local: the operator's side (:class:`SideConfig`).
        remote: the robot's side.
        plan: the scripted operator's steps, in order (:class:`StepConfig`).
        success: the predicates that make a trial a success, all of them
            (:class:`SuccessConfig`).
        events: objects moved during the task (:class:`EventConfig`).
        valve: settings of the built-in valve and the valve runner
            (:class:`ValveTaskConfig`); left out: the defaults.
    """

    name: str = ""
    local: SideConfig = field(default_factory=SideConfig)
    remote: SideConfig = field(default_factory=SideConfig)
    plan: list[StepConfig] = field(default_factory=list)
    success: list[SuccessConfig] = field(default_factory=list)
    events: list[EventConfig] = field(default_factory=list)
    valve: ValveTaskConfig | None = None
