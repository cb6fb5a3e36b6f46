"""Our robot and object models: the Franka Emika Panda (arm + hand) and the valve.

The model files live in the top-level ``models/`` folder, a Drake package named
``drake_teleop_models``; :func:`add_model_package` registers it so
``package://drake_teleop_models/...`` URIs resolve locally, with no network. Drake's own
``drake_models`` package is never used (it downloads on first use).

Panda frames (see ``models/README.md``): ``panda_link0`` is the arm base, ``panda_link8``
the flange, ``panda_hand`` the hand mount (flange turned by -pi/4 about its z axis) and
``panda_hand_tcp`` the tool centre point between the finger pads, 0.1034 m along the hand
z axis. The arm and the hand are separate model instances, so the arm's actuation input
port has the 7 joint torques and the hand's the 2 finger forces.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex

#: Name of the Drake/ROS package in ``models/package.xml``.
PACKAGE_NAME = "drake_teleop_models"

PANDA_ARM_URL = f"package://{PACKAGE_NAME}/panda/panda_arm.urdf"
PANDA_HAND_URL = f"package://{PACKAGE_NAME}/panda/panda_hand.urdf"

PANDA_ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_FINGER_JOINTS: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2")

#: Franka's published joint limits (rad, rad/s, N m), joints 1..7.
PANDA_Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
PANDA_V_MAX = np.array([2.175] * 4 + [2.61] * 3)
PANDA_TAU_MAX = np.array([87.0] * 4 + [12.0] * 3)
#: Finger travel per finger (m), the hand's continuous force (N) and finger speed (m/s).
PANDA_FINGER_MIN = 0.0
PANDA_FINGER_MAX = 0.04
PANDA_FINGER_FORCE_MAX = 70.0
PANDA_FINGER_V_MAX = 0.2

#: Franka's "ready" pose: elbow up, flange pointing down in front of the base.
PANDA_Q_HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

#: Flange (panda_link8) to hand mount, and hand mount to tool centre point.
X_FLANGE_HAND = RigidTransform(RotationMatrix.MakeZRotation(-np.pi / 4), np.zeros(3))
PANDA_TCP_OFFSET = 0.1034
X_HAND_TCP = RigidTransform(np.array([0.0, 0.0, PANDA_TCP_OFFSET]))


def models_dir() -> Path:
    """The ``models/`` folder of the source tree (the package root of ``drake_teleop_models``).

    Raises:
        FileNotFoundError: if the folder or its ``package.xml`` is missing, e.g. when the
            package was installed as a wheel rather than editable from a checkout.
    """
    path = Path(__file__).resolve().parents[1] / "models"
    if not (path / "package.xml").is_file():
        raise FileNotFoundError(
            f"drake_teleop model folder not found at {path} (expected {path / 'package.xml'}); "
            "install drake_teleop editable from a source checkout (pip install -e .)"
        )
    return path


def add_model_package(parser_or_package_map: Parser | PackageMap) -> PackageMap:
    """Registers ``drake_teleop_models`` -> :func:`models_dir` in a parser's package map.

    Registering twice is harmless; a *different* folder already registered under the same
    name is an error, since URIs would then silently resolve to other files.

    Args:
        parser_or_package_map: a :class:`Parser` (its ``package_map()`` is used) or a
            :class:`PackageMap`.

    Returns:
        The package map that now contains the package.
    """
    if isinstance(parser_or_package_map, Parser):
        package_map = parser_or_package_map.package_map()
    elif isinstance(parser_or_package_map, PackageMap):
        package_map = parser_or_package_map
    else:
        raise TypeError(
            f"expected a pydrake Parser or PackageMap, got {type(parser_or_package_map).__name__}"
        )
    path = models_dir()
    if package_map.Contains(PACKAGE_NAME):
        existing = Path(package_map.GetPath(PACKAGE_NAME)).resolve()
        if existing != path:
            raise ValueError(
                f"package {PACKAGE_NAME!r} is already registered at {existing}, not {path}"
            )
    else:
        package_map.Add(PACKAGE_NAME, str(path))
    return package_map


@dataclass(frozen=True)
class PandaHandles:
    """What :func:`add_panda` added to a plant.

    Attributes:
        arm: model instance of the arm (7 actuated revolute joints).
        hand: model instance of the hand (2 actuated prismatic fingers).
        base_frame: ``panda_link0``, welded to the world at ``X_WB``.
        flange_frame: ``panda_link8``.
        hand_frame: ``panda_hand`` (the flange turned by -pi/4 about z).
        end_effector_frame: ``panda_hand_tcp``, the tool centre point between the pads.
        arm_joint_names: ``panda_joint1`` .. ``panda_joint7``.
        finger_joint_names: ``panda_finger_joint1``, ``panda_finger_joint2``.
        q0: default arm configuration (7,) set on the joints.
        finger_q0: default finger positions (2,) set on the joints.
        X_WB: pose of the base in the world.
    """

    arm: ModelInstanceIndex
    hand: ModelInstanceIndex
    base_frame: Frame
    flange_frame: Frame
    hand_frame: Frame
    end_effector_frame: Frame
    arm_joint_names: tuple[str, ...] = PANDA_ARM_JOINTS
    finger_joint_names: tuple[str, ...] = PANDA_FINGER_JOINTS
    q0: np.ndarray = field(default_factory=lambda: PANDA_Q_HOME.copy())
    finger_q0: np.ndarray = field(default_factory=lambda: np.full(2, PANDA_FINGER_MAX))
    X_WB: RigidTransform = field(default_factory=RigidTransform)


def _check_q0(q0) -> tuple[np.ndarray, np.ndarray]:
    if q0 is None:
        return PANDA_Q_HOME.copy(), np.full(2, PANDA_FINGER_MAX)
    q = np.asarray(q0, dtype=float).ravel()
    if q.shape not in ((7,), (9,)):
        raise ValueError(f"q0 must have 7 (arm) or 9 (arm + fingers) entries, got {q.shape[0]}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"q0 has non-finite entries: {q}")
    arm, fingers = q[:7], (q[7:] if q.size == 9 else np.full(2, PANDA_FINGER_MAX))
    bad = np.flatnonzero((arm < PANDA_Q_MIN) | (arm > PANDA_Q_MAX))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"q0[{i}] = {arm[i]:.4f} rad is outside panda_joint{i + 1}'s limits "
            f"[{PANDA_Q_MIN[i]}, {PANDA_Q_MAX[i]}]"
        )
    if np.any(fingers < PANDA_FINGER_MIN) or np.any(fingers > PANDA_FINGER_MAX):
        raise ValueError(
            f"finger positions {fingers} outside [{PANDA_FINGER_MIN}, {PANDA_FINGER_MAX}] m"
        )
    return arm.copy(), fingers.copy()


def add_panda(
    plant: MultibodyPlant,
    *,
    name_prefix: str = "",
    X_WB: RigidTransform | None = None,
    q0=None,
) -> PandaHandles:
    """Adds a Panda arm and hand to ``plant``: base welded at ``X_WB``, hand on the flange.

    Args:
        plant: an unfinalised plant (registered with a SceneGraph for geometry).
        name_prefix: scopes the model instance names (``"<prefix>::panda"``,
            ``"<prefix>::panda_hand"``) so several Pandas fit in one plant; empty gives
            ``"panda"`` and ``"panda_hand"``.
        X_WB: pose of ``panda_link0`` in the world (default identity).
        q0: default configuration, 7 arm joint angles (fingers open) or 9 values with the
            two finger positions; default :data:`PANDA_Q_HOME`, fingers open.

    Returns:
        The model instances and frames, see :class:`PandaHandles`.

    Raises:
        ValueError: if the plant is finalised or ``q0`` is malformed / out of limits.
    """
    if plant.is_finalized():
        raise ValueError("add_panda needs an unfinalised MultibodyPlant")
    arm_q0, finger_q0 = _check_q0(q0)
    X_WB = RigidTransform() if X_WB is None else RigidTransform(X_WB)
    parser = Parser(plant, name_prefix)
    add_model_package(parser)
    (arm,) = parser.AddModels(url=PANDA_ARM_URL)
    (hand,) = parser.AddModels(url=PANDA_HAND_URL)
    base = plant.GetFrameByName("panda_link0", arm)
    flange = plant.GetFrameByName("panda_link8", arm)
    hand_frame = plant.GetFrameByName("panda_hand", hand)
    plant.WeldFrames(plant.world_frame(), base, X_WB)
    plant.WeldFrames(flange, hand_frame, X_FLANGE_HAND)
    scene_graph = parser.scene_graph()
    if scene_graph is not None:
        # The hand box grazes the forearm/wrist primitives near q6 = 0 and q6 = max, where
        # the real hand clears the tapered forearm; those contacts would be spurious.
        wrist = plant.CollectRegisteredGeometries(
            [plant.GetBodyByName(f"panda_link{i}", arm) for i in (5, 6, 7)]
        )
        gripper = plant.CollectRegisteredGeometries(
            [plant.get_body(i) for i in plant.GetBodyIndices(hand)]
        )
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(wrist, gripper)
        )
    for name, q in zip(PANDA_ARM_JOINTS, arm_q0, strict=True):
        plant.GetJointByName(name, arm).set_default_angle(q)
    for name, q in zip(PANDA_FINGER_JOINTS, finger_q0, strict=True):
        plant.GetJointByName(name, hand).set_default_translation(q)
    return PandaHandles(
        arm=arm,
        hand=hand,
        base_frame=base,
        flange_frame=flange,
        hand_frame=hand_frame,
        end_effector_frame=plant.GetFrameByName("panda_hand_tcp", hand),
        q0=arm_q0,
        finger_q0=finger_q0,
        X_WB=X_WB,
    )
