"""A person in the loop: the operator's hand target from Meshcat's sliders, keys and gamepad.

The person moves a hand target with the page's sliders (x, y, z, roll, pitch, yaw and the
gripper width), the keyboard (each slider has a decrease and an increase key, see
:class:`~.meshcat_operator_config.KeyBindings`) or a gamepad; the hand pulls the local end
effector toward it through the scripted operator's spring-damper
(:class:`~.operator_hand.HandSpring`). What the person would feel, that spring's force, is
drawn as an arrow at the end effector and its magnitude shown on the page.
"""

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatCone, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

from drake_teleop.operators.hand import (
    TARGET_SIZE,
    HandSpring,
)
from drake_teleop.operators.meshcat_operator_config import MeshcatOperatorConfig
from drake_teleop.robots.panda import PANDA_FINGER_MAX

_TARGET = ["x", "y", "z", "roll", "pitch", "yaw", "width"]
#: The context's discrete state: the hand target (m, degrees), the slider values last seen
#: (``seen_*``: a slider that differs from them was moved by the person), the stop flag
#: and the page's button counts.
HandState = namedview(
    "HandState",
    [*_TARGET, *(f"seen_{n}" for n in _TARGET), "stop", "stop_clicks0", "reset_clicks"],
)
_SEEN = slice(7, 14)

#: Slider labels on the page, in :data:`HandState` order (metres and degrees).
SLIDERS = (
    "hand x (m)",
    "hand y (m)",
    "hand z (m)",
    "hand roll (deg)",
    "hand pitch (deg)",
    "hand yaw (deg)",
    "gripper width (m)",
)
#: The read-only readout of the operator force's magnitude.
FORCE_READOUT = "force |F| (N)"
STOP_BUTTON = "Stop"
RESET_BUTTON = "Reset hand"
#: Meshcat path of what this system draws (the ghost hand, the force arrow).
DRAW_PATH = "interactive"

_GHOST = Rgba(0.2, 0.8, 0.3, 0.35)
_ARROW = Rgba(0.9, 0.2, 0.1, 0.9)
_MAX_WIDTH = 2 * PANDA_FINGER_MAX
#: MeshcatCone's apex is at its origin, opening along +z: flipped, it points along +z.
_FLIP = RotationMatrix.MakeXRotation(np.pi)


class MeshcatOperator(LeafSystem):
    """The person's hand: a hand target read from the Meshcat page, and the spring to it.

    Every ``update_period`` the controls are read into the discrete state (a
    :data:`HandState`): the sliders' values, then the gamepad (its left stick moves the
    target in x and y, the right stick in z, the triggers close and open the gripper; the
    sliders follow), the "Reset hand" button (target back to the start pose) and the
    Stop button (``stop`` becomes 1). The hand's wrench on the end effector is the
    scripted operator's saturated spring-damper toward the target (the target at rest).
    Every ``draw_period`` a publish event draws the target as a ghost gripper, the force
    as an arrow from the end effector, and sets the force readout.

    The controls live in one page shared by every context of this system: two
    simulations of it read the same sliders.

    .. pydrake_system::

        name: MeshcatOperator
        input_ports:
        - ee_pose
        - ee_velocity
        output_ports:
        - applied_spatial_force
        - wrench
        - gripper_width
        - hand_target
        - stop

    Ports:
        ee_pose (7): the local end effector's measured pose ``[p_WE, q_WE]``.
        ee_velocity (6): its spatial velocity ``[w_WE_W, v_WE_W]``.
        applied_spatial_force (abstract): ``list[ExternallyAppliedSpatialForce]`` for the
            local plant.
        wrench (6): ``[torque, force]`` on the end effector (world frame, at E): what the
            person feels.
        gripper_width (1): the gripper command (m).
        hand_target (7): the hand target pose ``[p, q wxyz]``.
        stop (1): 1 once the page's Stop button was clicked (or its key pressed).

    Args:
        meshcat: the page's Meshcat.
        plant: the (finalized) local plant.
        end_effector_frame: the frame E the hand holds; the force acts at its origin.
        X_WE0: the hand target's start pose (the end effector's at ``q0``).
        config: the controls and the hand's impedance.
        initial_gripper_width: the gripper slider's start value (m).
    """

    def __init__(
        self,
        meshcat: Meshcat,
        plant,
        end_effector_frame,
        X_WE0: RigidTransform,
        config: MeshcatOperatorConfig | None = None,
        *,
        initial_gripper_width: float = 0.076,
    ):
        super().__init__()
        config = MeshcatOperatorConfig() if config is None else config
        config.validate()
        self._meshcat = meshcat
        self._config = config
        rpy = np.rad2deg(RollPitchYaw(X_WE0.rotation()).vector())
        self._start = np.r_[X_WE0.translation(), rpy, initial_gripper_width]
        self._add_controls()

        self._pose_in = self.DeclareVectorInputPort("ee_pose", 7)
        self._vel_in = self.DeclareVectorInputPort("ee_velocity", 6)
        x0 = HandState(np.zeros(len(HandState._fields)))
        x0[:7] = self._start
        x0[_SEEN] = self._start
        self._xd = self.DeclareDiscreteState(x0[:])
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(config.update_period, 0.0, self._read_controls)
        self.DeclarePeriodicPublishEvent(config.draw_period, 0.0, self._draw)

        xd_ticket = {self.discrete_state_ticket(self._xd)}
        self._target = self.DeclareCacheEntry(
            description="hand target",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(TARGET_SIZE)),
                calc=self._calc_target,
            ),
            prerequisites_of_calc=xd_ticket,
        )
        self._hand = HandSpring(
            self, end_effector_frame, self._target, self._pose_in, self._vel_in, config.hand
        )
        self.DeclareVectorOutputPort(
            "gripper_width",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, self._state(c).width),
            prerequisites_of_calc=xd_ticket,
        )
        self._hand.declare_target_ports(self, width=False)  # its width is its state's
        self.DeclareVectorOutputPort(
            "stop",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, self._state(c).stop),
            prerequisites_of_calc=xd_ticket,
        )

    # ----- the page -----
    def _add_controls(self) -> None:
        mc, cfg, keys = self._meshcat, self._config, self._config.keys
        r, a = cfg.position_range, cfg.angle_range_deg
        bindings = (keys.x, keys.y, keys.z, keys.roll, keys.pitch, keys.yaw, keys.gripper)
        self._lo, self._hi = np.zeros(7), np.zeros(7)
        for i, (name, (dec, inc)) in enumerate(zip(SLIDERS, bindings, strict=True)):
            v = self._start[i]
            if i < 3:
                lo, hi, step = v - r, v + r, cfg.position_step
            elif i < 6:
                lo, hi, step = v - a, v + a, cfg.angle_step_deg
            else:
                lo, hi, step = 0.0, _MAX_WIDTH, cfg.gripper_step
            self._lo[i], self._hi[i] = lo, hi
            # Meshcat rounds the shown value to the step; the target keeps the exact start.
            mc.AddSlider(name, lo, hi, step, v, decrement_keycode=dec, increment_keycode=inc)
        mc.AddSlider(FORCE_READOUT, 0.0, cfg.hand.max_force, 0.1, 0.0)
        mc.AddButton(STOP_BUTTON, keys.stop)
        mc.AddButton(RESET_BUTTON, keys.reset)
        # The ghost hand (in the target frame T, which is E's pose) and the arrow parts.
        mc.SetObject(f"{DRAW_PATH}/hand_target/palm", Box(0.06, 0.21, 0.065), _GHOST)
        mc.SetTransform(f"{DRAW_PATH}/hand_target/palm", RigidTransform([0.0, 0.0, -0.07]))
        mc.SetObject(f"{DRAW_PATH}/hand_target/tcp", Sphere(0.008), _GHOST)
        for finger in ("left", "right"):
            mc.SetObject(f"{DRAW_PATH}/hand_target/{finger}", Box(0.02, 0.018, 0.05), _GHOST)
        # A unit-length shaft from z = 0 to 1 (scaled per redraw) and a cone head.
        mc.SetObject(f"{DRAW_PATH}/force/shaft/body", Cylinder(0.006, 1.0), _ARROW)
        mc.SetTransform(f"{DRAW_PATH}/force/shaft/body", RigidTransform([0.0, 0.0, 0.5]))
        mc.SetObject(f"{DRAW_PATH}/force/head", MeshcatCone(0.04, 0.018, 0.018), _ARROW)
        mc.SetProperty(f"{DRAW_PATH}/force", "visible", False)

    def delete_controls(self) -> None:
        """Removes this system's sliders, buttons and drawings from the page."""
        for name in (*SLIDERS, FORCE_READOUT):
            self._meshcat.DeleteSlider(name)
        for name in (STOP_BUTTON, RESET_BUTTON):
            self._meshcat.DeleteButton(name)
        self._meshcat.Delete(DRAW_PATH)

    def _state(self, context):
        return HandState(context.get_discrete_state(self._xd).get_value())

    # ----- events -----
    def _initialize(self, context, discrete_state) -> None:
        x = HandState(discrete_state.get_mutable_vector(self._xd).get_mutable_value())
        x[:7] = self._start
        for i, name in enumerate(SLIDERS):
            x[7 + i] = self._meshcat.SetSliderValue(name, self._start[i])
        x.stop = 0.0
        # Clicks before this simulation started do not stop or reset it.
        x.stop_clicks0 = self._meshcat.GetButtonClicks(STOP_BUTTON)
        x.reset_clicks = self._meshcat.GetButtonClicks(RESET_BUTTON)

    def _read_controls(self, context, discrete_state) -> None:
        mc = self._meshcat
        x = HandState(discrete_state.get_mutable_vector(self._xd).get_mutable_value())
        # The page's values are side inputs: read here, once per update, into the state.
        sliders = np.array([mc.GetSliderValue(name) for name in SLIDERS])
        target = x[:7].copy()
        moved = sliders != x[_SEEN]  # dragged or keyed by the person since the last read
        target[moved] = sliders[moved]
        x[_SEEN] = sliders
        gamepad = mc.GetGamepad()
        if gamepad.index is not None:
            # The target keeps the sticks' sub-step motion; the sliders show it rounded.
            for i in self._gamepad_step(gamepad, target):
                x[7 + i] = mc.SetSliderValue(SLIDERS[i], target[i])
        clicks = mc.GetButtonClicks(RESET_BUTTON)
        if clicks > x.reset_clicks:
            x.reset_clicks = clicks
            target = self._start.copy()
            for i, name in enumerate(SLIDERS):
                x[7 + i] = mc.SetSliderValue(name, target[i])
        x[:7] = target
        if mc.GetButtonClicks(STOP_BUTTON) > x.stop_clicks0:
            x.stop = 1.0

    def _gamepad_step(self, gamepad, values) -> list[int]:
        """Moves ``values`` (in place, within the sliders' ranges) by one update of the
        gamepad's sticks and triggers (standard mapping: axes 0, 1 the left stick, 3 the
        right stick's vertical; buttons 6 and 7 the triggers); returns the indices it
        moved."""
        cfg = self._config
        dz = cfg.gamepad_deadzone
        axes = np.asarray(gamepad.axes, dtype=float)
        step = cfg.gamepad_speed * cfg.update_period
        moved = []
        # Left stick up (negative axis 1) pushes the hand away (+x), left (negative axis 0)
        # to +y, right stick up (negative axis 3) up (+z).
        for i, axis in ((0, 1), (1, 0), (2, 3)):
            if axis < len(axes) and abs(axes[axis]) > dz:
                values[i] -= step * axes[axis]
                moved.append(i)
        buttons = np.asarray(gamepad.button_values, dtype=float)
        if len(buttons) > 7:
            close, open_ = buttons[6], buttons[7]
            if max(close, open_) > dz:
                values[6] += 0.1 * cfg.update_period * (open_ - close)
                moved.append(6)
        np.clip(values, self._lo, self._hi, out=values)
        return moved

    def _draw(self, context) -> EventStatus:
        mc, cfg = self._meshcat, self._config
        x = self._state(context)
        X_WT = _transform(self._target.Eval(context))
        mc.SetTransform(f"{DRAW_PATH}/hand_target", X_WT)
        half = 0.5 * min(max(x.width, 0.0), _MAX_WIDTH)
        for finger, sign in (("left", 1.0), ("right", -1.0)):
            mc.SetTransform(
                f"{DRAW_PATH}/hand_target/{finger}",
                RigidTransform([0.0, sign * (half + 0.009), -0.02]),
            )
        f = self._hand.wrench.Eval(context).w[3:]
        magnitude = float(np.linalg.norm(f))
        mc.SetSliderValue(FORCE_READOUT, round(magnitude, 1))
        length = magnitude * cfg.force_arrow_scale
        path = f"{DRAW_PATH}/force"
        if length < 1e-3:
            mc.SetProperty(path, "visible", False)
            return EventStatus.Succeeded()
        p_WE = self._pose_in.Eval(context)[:3]
        # The arrow's z axis along the force; the unit shaft scaled to the length (a scale
        # and two transforms per redraw, no new geometry), the head at its tip.
        R = RotationMatrix.MakeFromOneVector(f / magnitude, 2)
        mc.SetTransform(path, RigidTransform(R, p_WE))
        mc.SetProperty(f"{path}/shaft", "scale", [1.0, 1.0, length])
        mc.SetTransform(f"{path}/head", RigidTransform(_FLIP, [0.0, 0.0, length]))
        mc.SetProperty(path, "visible", True)
        return EventStatus.Succeeded()

    # ----- outputs -----
    def _calc_target(self, context, value) -> None:
        """The hand target at rest: ``[p, q, 0 (6), width]`` (see :class:`HandSpring`)."""
        x = self._state(context)
        target = value.get_mutable_value()
        target[:7] = _pose_vector(x[:6])
        target[13] = x.width


def _pose_vector(xyz_rpy_deg) -> np.ndarray:
    """``[p, q wxyz]`` of a pose given as x, y, z (m), roll, pitch, yaw (degrees)."""
    v = np.asarray(xyz_rpy_deg, dtype=float)
    q = RollPitchYaw(np.deg2rad(v[3:6])).ToQuaternion().wxyz()
    return np.r_[v[:3], q]


def _transform(pose) -> RigidTransform:
    from pydrake.common.eigen_geometry import Quaternion

    q = np.asarray(pose[3:7], dtype=float)
    return RigidTransform(Quaternion(q / np.linalg.norm(q)), pose[:3])


__all__ = ["FORCE_READOUT", "HandState", "MeshcatOperator", "SLIDERS", "STOP_BUTTON"]
