"""The scripted human operator: an arm holding the local robot's end effector.

The hand is a spring-damper (force and torque) between the end effector and a hand
target. The target follows a closed-loop script of way-poses: it moves with minimum-jerk
timing from the previous way-pose to the next, then the operator waits until the end
effector has arrived within tolerance (or a timeout expires) before moving on, the way a
person does when the robot lags or is held back.
"""

from collections.abc import Sequence

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import (
    AbstractParameterIndex,
    LeafSystem,
    ValueProducer,
)

from drake_teleop.mappings import quaternion as quat
from drake_teleop.operators._kernels import min_jerk_target

# operator_gains and operator_wrench are imported from here too (they predate operator_hand).
from drake_teleop.operators.hand import (
    TARGET_SIZE,
    HandSpring,
    declare_progress_ports,
)
from drake_teleop.operators.scripted_config import (
    OperatorParams,
    Waypoint,
    pose_vector,
)

#: The script's progress, the operator's first discrete state group.
#:
#: Attributes:
#:     waypoint: index of the waypoint being approached (the script's length when done).
#:     phase: ``_MOVING``, ``_WAITING`` (for arrival) or ``_HOLDING``.
#:     t_segment: when the current segment's motion started (s).
#:     t_wait: when the waiting or holding phase started (s).
#:     done: 1 once every waypoint has been reached or timed out.
#:     timeouts: how many waypoints were passed by timeout rather than by arrival.
#:     start_width: the gripper command at the start of the current segment (m).
#:     waited: total time held at ``wait_until_ready`` waypoints because ``busy`` was 1 (s).
ScriptState = namedview(
    "ScriptState",
    ["waypoint", "phase", "t_segment", "t_wait", "done", "timeouts", "start_width", "waited"],
)
_WAYPOINT, _DONE = ScriptState._fields.index("waypoint"), ScriptState._fields.index("done")
# Values of ScriptState.phase.
_MOVING, _WAITING, _HOLDING = 0.0, 1.0, 2.0


class _Script:
    """The validated waypoints as arrays: the operator's abstract parameter.

    Attributes:
        goals: ``(N, 7)`` goal poses ``[p, q_wxyz]``.
        timing: ``(N, 7)`` rows ``[duration, width, position tolerance, angle tolerance,
            timeout, hold, wait_until_ready (0/1)]``.
    """

    __slots__ = ("goals", "timing")

    def __init__(self, script: Sequence[Waypoint]):
        self.goals = np.zeros((len(script), 7))
        self.timing = np.zeros((len(script), 7))
        for i, wp in enumerate(script):
            if not isinstance(wp, Waypoint):
                raise TypeError(f"script[{i}] must be a Waypoint, got {type(wp).__name__}")
            try:
                self.goals[i] = pose_vector(wp.pose)
            except ValueError as e:
                raise ValueError(f"script[{i}].pose: {e}") from None
            row = (
                wp.duration_s,
                wp.gripper_width,
                wp.position_tolerance,
                wp.angle_tolerance,
                wp.timeout_s,
                wp.hold_s,
            )
            if not np.isfinite(row).all() or min(row) < 0:
                raise ValueError(
                    f"script[{i}] durations, width and tolerances must be finite and >= 0; got {wp}"
                )
            self.timing[i] = (*row, 1.0 if wp.wait_until_ready else 0.0)

    def __len__(self) -> int:
        return len(self.goals)


class ScriptedOperator(LeafSystem):
    """A spring-damper hand following a closed-loop script of :class:`Waypoint` s.

    The wrench on the end effector is
    ``f = K (p_t - p_WE) + D (v_t - v_WE)`` and
    ``tau = K_r theta_axis(q_t * conj(q_WE)) + D_r (w_t - w_WE)``, each saturated in norm,
    where ``(p_t, q_t, v_t, w_t)`` is the minimum-jerk hand target. At every
    ``update_period`` the script logic (discrete state) switches from moving to waiting
    when the segment's duration has elapsed, to holding when the end effector is within
    tolerance or the wait exceeds ``timeout_s``, and to the next waypoint after ``hold_s``
    (at a ``wait_until_ready`` waypoint only once the optional ``busy`` input is 0).
    The first segment starts from the end effector's pose at initialization. After the last
    waypoint the hand keeps holding it and ``done`` is 1.

    Everything a simulation changes lives in the context: the script itself is an
    abstract parameter (the constructor's ``script`` is its default; :meth:`set_script`
    gives one context another), and the progress is discrete state in two groups, a
    :data:`ScriptState` and the current segment's start pose ``[p, q_wxyz]``.

    .. pydrake_system::

        name: ScriptedOperator
        input_ports:
        - ee_pose
        - ee_velocity
        - busy
        output_ports:
        - applied_spatial_force
        - wrench
        - gripper_width
        - waypoint_index
        - done
        - hand_target

    Ports:
        ee_pose (7): the local end effector's measured pose.
        ee_velocity (6): its measured spatial velocity.
        busy (1, optional): while > 0.5 the operator does not leave a
            ``wait_until_ready`` waypoint (it keeps holding it), the way a person waits
            for the remote robot to stop re-aligning before grasping. Unconnected: never
            waits.
        applied_spatial_force (abstract): ``list[ExternallyAppliedSpatialForce]`` for
            ``plant.get_applied_spatial_force_input_port()``.
        wrench (6): the applied ``[torque, force]`` in the world frame at the end effector
            origin: the paper's interaction force of the local robot.
        gripper_width (1): gripper opening command (m).
        waypoint_index (1): index of the waypoint being approached (the script's length
            when done).
        done (1): 1 once every waypoint has been reached or timed out, else 0.
        hand_target (7): the current hand target pose.

    Args:
        plant: the (finalized) local plant.
        end_effector_frame: the frame E the hand holds; the force acts at its origin.
        script: the default waypoints, in order (may be empty: the hand then holds the
            start pose).
        params: arm impedance and limits.
    """

    def __init__(
        self,
        plant,
        end_effector_frame,
        script: Sequence[Waypoint],
        *,
        params: OperatorParams | None = None,
    ):
        super().__init__()
        params = OperatorParams() if params is None else params
        params.validate()
        self._params = params
        self._script = self.DeclareAbstractParameter(AbstractValue.Make(_Script(script)))

        self._pose_in = self.DeclareVectorInputPort("ee_pose", 7)
        self._vel_in = self.DeclareVectorInputPort("ee_velocity", 6)
        self._busy_in = self.DeclareVectorInputPort("busy", 1)
        state0 = ScriptState.Zero()
        state0.start_width = params.initial_gripper_width
        self._state = self.DeclareDiscreteState(state0[:])
        self._start = self.DeclareDiscreteState(np.r_[0.0, 0.0, 0.0, quat.IDENTITY])
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(params.update_period, 0.0, self._advance)

        # The current segment (start, goal, timing) changes only at the discrete updates;
        # the target on it changes with time. Splitting the two keeps the per-step work
        # (at the plant's rate) to the minimum-jerk kernel.
        self._segment = self.DeclareCacheEntry(
            description="script segment",
            value_producer=ValueProducer(
                allocate=lambda: Value[object](None), calc=self._calc_segment
            ),
            prerequisites_of_calc={
                self.discrete_state_ticket(self._state),
                self.discrete_state_ticket(self._start),
                self.abstract_parameter_ticket(AbstractParameterIndex(self._script)),
            },
        )
        self._target = self.DeclareCacheEntry(
            description="hand target",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(TARGET_SIZE)),
                calc=self._calc_target,
            ),
            prerequisites_of_calc={self.time_ticket(), self._segment.ticket()},
        )
        self._hand = HandSpring(
            self, end_effector_frame, self._target, self._pose_in, self._vel_in, params
        )
        self._hand.declare_target_ports(self)
        declare_progress_ports(self, self._state, _WAYPOINT, _DONE)

    @property
    def params(self) -> OperatorParams:
        return self._params

    def set_script(self, context, script: Sequence[Waypoint]) -> None:
        """Gives ``context`` (this system's) its own script instead of the default.

        Call it before the simulator is initialized: initialization starts the script
        from the end effector's pose. Set later, the new script takes over at the current
        waypoint index (the progress is not reset; past its end the operator is done).

        Raises:
            TypeError, ValueError: a bad waypoint (named by its index).
        """
        context.get_mutable_abstract_parameter(self._script).set_value(_Script(script))

    def num_waypoints(self, context) -> int:
        """Length of ``context``'s script."""
        return len(self._script_of(context))

    def timeouts(self, context) -> int:
        """How many waypoints were passed by timeout rather than by arrival."""
        return int(self._script_state(context).timeouts)

    def wait_s(self, context) -> float:
        """Total time held at ``wait_until_ready`` waypoints because ``busy`` was 1 (s,
        in steps of ``params.update_period``)."""
        return float(self._script_state(context).waited)

    def is_done(self, context) -> bool:
        return bool(self._script_state(context).done)

    def waypoint_index(self, context) -> int:
        return int(self._script_state(context).waypoint)

    def _script_of(self, context) -> _Script:
        return context.get_abstract_parameter(self._script).get_value()

    def _script_state(self, context) -> ScriptState:
        return ScriptState(context.get_discrete_state(self._state).get_value())

    # ----- discrete logic -----
    def _initialize(self, context, discrete_state) -> None:
        x = ScriptState(discrete_state.get_mutable_vector(self._state).get_mutable_value())
        x[:] = 0.0
        x.start_width = self._params.initial_gripper_width
        x.t_segment = context.get_time()
        x.done = 1.0 if len(self._script_of(context)) == 0 else 0.0
        start = discrete_state.get_mutable_vector(self._start).get_mutable_value()
        start[:] = self._pose_in.Eval(context)

    def _advance(self, context, discrete_state) -> None:
        x = ScriptState(discrete_state.get_mutable_vector(self._state).get_mutable_value())
        if x.done:
            return
        t = context.get_time()
        i = int(x.waypoint)
        script = self._script_of(context)
        if i >= len(script):  # set_script gave a running context a shorter script
            x.done = 1.0
            return
        duration, width, ptol, atol, timeout, hold, gated = script.timing[i]
        if x.phase == _MOVING and t - x.t_segment >= duration - 1e-9:
            x.phase = _WAITING
            x.t_wait = t
        if x.phase == _WAITING:
            pose = self._pose_in.Eval(context)
            goal = script.goals[i]
            arrived = (
                np.linalg.norm(pose[:3] - goal[:3]) <= ptol
                and float(quat.angle(pose[3:], goal[3:])) <= atol
            )
            if arrived or t - x.t_wait >= timeout - 1e-9:
                if not arrived:
                    x.timeouts += 1
                x.phase = _HOLDING
                x.t_wait = t
        if x.phase == _HOLDING and t - x.t_wait >= hold - 1e-9:
            if gated and self._busy_in.HasValue(context) and self._busy_in.Eval(context)[0] > 0.5:
                x.waited += self._params.update_period
                return
            discrete_state.get_mutable_vector(self._start).get_mutable_value()[:] = script.goals[i]
            x.start_width = width
            x.waypoint = i + 1
            x.phase = _MOVING
            x.t_segment = t
            if i + 1 == len(script):
                x.done = 1.0

    # ----- continuous outputs -----
    def _calc_segment(self, context, value) -> None:
        """The minimum-jerk kernel's arguments but time: ``(start, start_width,
        t_segment, done, goal, duration, width)``."""
        x = self._script_state(context)
        start = context.get_discrete_state(self._start).get_value().copy()
        script = self._script_of(context)
        n = len(script.goals)
        if n:
            i = min(int(x.waypoint), n - 1)
            goal, duration, width = script.goals[i], script.timing[i, 0], script.timing[i, 1]
        else:
            goal, duration, width = start, 0.0, 0.0
        value.set_value(
            (start, float(x.start_width), float(x.t_segment), float(x.done), goal)
            + (float(duration), float(width))
        )

    def _calc_target(self, context, value) -> None:
        """[p_t (3), q_t (4), w_t (3), v_t (3), width (1)] at the context's time."""
        min_jerk_target(*self._segment.Eval(context), context.get_time(), value.get_mutable_value())


__all__ = ["ScriptState", "ScriptedOperator"]
