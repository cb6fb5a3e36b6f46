"""What a recording holds: the dataset's features, built from the bilateral diagram's
logged signals.

Each vector feature is the concatenation of some of the diagram's logged signals (the
loggers of :func:`drake_teleop.teleop.handles.add_loggers`, by name), read from the same
output ports the loggers read, so a recorded frame equals the Drake logs at the same
simulated time (to float32, LeRobot's dtype for training data):

* ``observation.state``: both robots' joint positions and velocities, end-effector poses,
  gripper widths, and the operator's wrench on the local end effector;
* ``observation.environment_state``: each remote valve's angle and rate (the task's
  objects; the local side has valves of its own only for some methods, and a dataset's
  features must not depend on the method), and each logged object pose
  (``<side>_object_<name>_pose``: a pick task's free objects on both sides, as
  :class:`~drake_teleop.tasks.pick.trial.TrialObjects` logs them);
* ``action``: what drives the local side (the operator's hand target and gripper
  command) and the mapped remote reference (pose and velocity, as the remote controller
  receives it after the link);
* ``observation.images.<camera>``: each camera's RGB frame (a video feature).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "ACTION",
    "ENVIRONMENT_STATE",
    "STATE",
    "FeatureLayout",
    "image_key",
    "make_layout",
]

STATE = "observation.state"
ENVIRONMENT_STATE = "observation.environment_state"
ACTION = "action"

_POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")
_VELOCITY = ("wx", "wy", "wz", "vx", "vy", "vz")
_WRENCH = ("tx", "ty", "tz", "fx", "fy", "fz")


def image_key(camera: str) -> str:
    """The dataset key of a camera's video (``observation.images.remote_wrist``)."""
    return f"observation.images.{camera}"


@dataclass
class FeatureLayout:
    """Which logged signals make each vector feature, and its element names.

    Attributes:
        signals: ``{feature key: [(logger name, size), ...]}`` in concatenation order.
        names: ``{feature key: [element name, ...]}``.
        cameras: the camera names, in order.
        image_shape: ``(height, width, 3)``.
    """

    signals: dict
    names: dict
    cameras: tuple
    image_shape: tuple

    def features(self) -> dict:
        """The ``features`` argument of ``LeRobotDataset.create``."""
        out = {
            key: {"dtype": "float32", "shape": (len(self.names[key]),), "names": self.names[key]}
            for key in self.signals
        }
        for camera in self.cameras:
            out[image_key(camera)] = {
                "dtype": "video",
                "shape": self.image_shape,
                "names": ["height", "width", "channels"],
            }
        return out


def _element_names(name: str, size: int, joint_names: dict) -> list[str]:
    for side in ("local", "remote"):
        if name == f"{side}_arm_state":
            joints = list(joint_names.get(side, ()))
            if len(joints) != size // 2:
                joints = [f"joint{i}" for i in range(size // 2)]
            return [f"{side}.q.{j}" for j in joints] + [f"{side}.v.{j}" for j in joints]
    suffixes = {"_pose": _POSE, "_velocity": _VELOCITY, "_wrench": _WRENCH, "_hand_target": _POSE}
    for suffix, parts in suffixes.items():
        if name.endswith(suffix) and size == len(parts):
            return [f"{name}.{p}" for p in parts]
    if name.endswith("_state") and size == 2:  # a valve: [angle, rate]
        return [f"{name[: -len('_state')]}.angle", f"{name[: -len('_state')]}.rate"]
    if size == 1:
        return [name]
    return [f"{name}.{i}" for i in range(size)]


#: The logged signals of each vector feature, in order (those a diagram lacks are left
#: out: a robot without a hand has no width, a run without operator no hand target).
_STATE_SIGNALS = (
    "local_arm_state",
    "remote_arm_state",
    "local_ee_pose",
    "remote_ee_pose",
    "local_gripper_width",
    "remote_gripper_width",
    "operator_wrench",
)
_ACTION_SIGNALS = (
    "operator_hand_target",
    "gripper_command",
    "remote_reference_pose",
    "remote_reference_velocity",
)


def _is_object_pose(name: str) -> bool:
    """An object's pose signal: ``<side>_object_<name>_pose``."""
    return name.endswith("_pose") and any(
        name.startswith(f"{side}_object_") for side in ("local", "remote")
    )


def make_layout(
    sizes: dict, *, joint_names: dict, cameras=(), image_shape=(240, 320, 3)
) -> FeatureLayout:
    """The layout of a recording of a diagram whose loggers have ``sizes``.

    Args:
        sizes: ``{logger name: vector size}`` of the diagram's loggers.
        joint_names: ``{side: arm joint names}`` for the state's element names.
        cameras: the camera names.
        image_shape: ``(height, width, 3)``.
    """
    valves = sorted(
        n
        for n in sizes
        if n.startswith("remote_")
        and n.endswith("_state")
        and n != "remote_arm_state"
        and sizes[n] == 2
    )
    objects = sorted(n for n in sizes if _is_object_pose(n) and sizes[n] == 7)
    groups = {
        STATE: _STATE_SIGNALS,
        ENVIRONMENT_STATE: (*valves, *objects),
        ACTION: _ACTION_SIGNALS,
    }
    signals, names = {}, {}
    for key, wanted in groups.items():
        chosen = [(n, sizes[n]) for n in wanted if n in sizes]
        if not chosen:
            continue
        signals[key] = chosen
        names[key] = [e for n, size in chosen for e in _element_names(n, size, joint_names)]
    return FeatureLayout(
        signals=signals, names=names, cameras=tuple(cameras), image_shape=tuple(image_shape)
    )


def teleop_features(robots: dict, sizes: dict, *, cameras=(), image_shape=(240, 320, 3)) -> dict:
    """The features of a recorded bilateral run, without building its diagram: the
    signals the bilateral diagram logs for ``robots`` (both simulated: arm states,
    end-effector poses, gripper widths), the operator's and the mapped reference's, and
    the task's own ``sizes`` (valve states, object poses). Each trial's built diagram
    must give the same (the recording checks it at the trial's first frame).

    Args:
        robots: ``{side: RobotConfig}``.
        sizes: ``{logger name: vector size}`` of the task's signals.
        cameras, image_shape: as :func:`make_layout`'s.
    """
    all_sizes = {}
    for side, robot in robots.items():
        all_sizes[f"{side}_arm_state"] = 2 * len(robot.arm_joints)
        all_sizes[f"{side}_ee_pose"] = 7
        if robot.gripper != "none":
            all_sizes[f"{side}_gripper_width"] = 1
    all_sizes.update(
        operator_wrench=6,
        operator_hand_target=7,
        gripper_command=1,
        remote_reference_pose=7,
        remote_reference_velocity=6,
    )
    all_sizes.update(sizes)
    layout = make_layout(
        all_sizes,
        joint_names={side: list(r.arm_joints) for side, r in robots.items()},
        cameras=cameras,
        image_shape=image_shape,
    )
    return layout.features()
