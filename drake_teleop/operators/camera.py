"""An operator who aims by what it sees: corrective sub-movements from noisy, late looks.

The scripted operator (:class:`~drake_teleop.operators.scripted.ScriptedOperator`) knows
where its targets are and waits for the end effector to arrive. This one only knows what
it perceives: it watches a gripper and its valves (the remote ones through a video camera
with latency for the direct baseline, the local ones directly with a learned mapping),
looks after each movement, sees the gripper-to-target offset
with a random error (depth along the camera's line of sight, lateral, angle), and makes
a corrective sub-movement of its hand by that offset until the gripper looks aligned.
After closing it checks on the video that the fingers hold the bar and, if they closed on
nothing, opens, backs off and tries that valve again; after turning it checks that the
valve reached its mark and turns on by the shortfall it sees.

The hand is the same spring-damper as the scripted operator's
(:class:`~.operator_hand.HandSpring`), driven by a minimum-jerk target between the hand's
way-poses (the compiled kernels of :mod:`._operator_kernels`). What a look perceives is
:mod:`.camera_perception`'s model; the plan's steps are :mod:`.camera_plan`'s.
"""

# No `from __future__ import annotations`: the params module is YAML-loaded.
from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_teleop.operators._kernels import min_jerk_target
from drake_teleop.operators.camera_config import CameraOperatorParams
from drake_teleop.operators.camera_perception import (
    CameraPerception,
    pose_of,
)
from drake_teleop.operators.camera_plan import (
    LABELS,
    CameraStep,
)
from drake_teleop.operators.hand import (
    TARGET_SIZE,
    HandSpring,
    declare_progress_ports,
)
from drake_teleop.operators.scripted_config import (
    OperatorParams,
    pose_vector,
)

_ALIGN = (0, 1)  # pregrasp, approach: closed-loop alignment on the watched gripper

# Discrete state (one vector; the minimum-jerk kernel reads the segment's start pose,
# start width, start time and the done flag from it).
_IDX, _PHASE, _T_SEG, _T_WAIT, _DONE, _TIMEOUTS, _W0 = range(7)
_P0 = slice(7, 14)
_G = slice(14, 21)  # goal pose of the current movement (local world)
_WG, _DUR, _NMOVE, _NLOOK, _RETRY, _AFTER = 21, 22, 23, 24, 25, 26
_GCLOSE = slice(27, 34)  # hand pose when the gripper closed (turns are relative to it)
_CORR, _RETRIES, _MISSES = 34, 35, 36
_NX = 37
# Phases, and what follows a movement.
_MOVING, _WAITING = 0.0, 1.0
_LOOK_ALIGN, _LOOK_GRASP, _LOOK_TURN, _ADVANCE, _RESTART = 0.0, 1.0, 2.0, 3.0, 4.0


class CameraOperator(LeafSystem):
    """A spring-damper hand that aims by noisy, delayed looks (see the module docstring).

    Every ``update_period`` the step logic runs: a movement ends after its duration; the
    operator then waits ``latency + reaction_s`` (the video has to show the result, and
    judging takes time) and looks. In ``pregrasp`` and ``approach`` a look perceives the
    watched gripper's pose relative to the step's target with a fresh random error
    (std ``depth_std_m`` along the line of sight from ``camera_xyz`` to ``look_at_xyz``,
    ``lateral_std_m`` across it, ``angle_std_deg`` per axis, all times ``error_scale``);
    within the step's tolerances the step is done, else the hand makes a corrective
    sub-movement by the perceived offset (carried into the local world by ``X_LW``), up
    to ``max_corrections``. After ``close`` a watched gripper narrower than
    ``miss_width_m`` means a miss: open, and start the valve over from its pre-grasp (up
    to ``max_retries``). After the valve's last ``turn`` the perceived valve angle short
    of its mark by more than ``turn_tolerance_deg`` is turned on. ``open``, ``retreat``
    and ``home`` are single movements relative to the current hand pose (``home``: to its
    target).

    .. pydrake_system::

        name: CameraOperator
        input_ports:
        - ee_pose
        - ee_velocity
        - observation
        output_ports:
        - applied_spatial_force
        - wrench
        - gripper_width
        - waypoint_index
        - done
        - hand_target

    Ports:
        ee_pose (7), ee_velocity (6): the local end effector (the hand holds it).
        observation (8 + 2 n): what the operator sees, already delayed by the video:
            the watched gripper's pose ``[p, q]`` (7), its finger width (1) and each
            watched valve's ``[angle, rate]`` (2 each).
        applied_spatial_force, wrench, gripper_width, hand_target: as the scripted
            operator's.
        waypoint_index (1): index of the current step (it goes back on a re-grasp).
        done (1): 1 once the plan has ended.

    Args:
        plant: the finalized local plant.
        end_effector_frame: the frame the hand holds.
        steps: the plan.
        X_LW: the transform from the watched world to the local world that the operator
            assumes (the direct mapping's base transform, or the identity when it watches
            the local side).
        num_valves: valves in the observation.
        params: the hand's impedance (as the scripted operator's).
        camera: perception and behaviour; ``latency_s`` and the error scale must already
            be those of the view (the caller delays the observation by ``latency_s``).
        speed_scale: > 1 is a faster operator (divides ``correction_s``; the steps'
            durations and holds are given already scaled).
        seed: seed of the perception noise.
    """

    def __init__(
        self,
        plant,
        end_effector_frame,
        steps: Sequence[CameraStep],
        *,
        X_LW: RigidTransform,
        num_valves: int,
        params: OperatorParams | None = None,
        camera: CameraOperatorParams | None = None,
        speed_scale: float = 1.0,
        seed: int = 0,
    ):
        super().__init__()
        params = OperatorParams() if params is None else params
        params.validate()
        camera = CameraOperatorParams() if camera is None else camera
        camera.validate()
        if not np.isfinite(speed_scale) or speed_scale <= 0:
            raise ValueError(f"speed_scale must be > 0, got {speed_scale}")
        self._params, self._camera = params, camera
        self._speed = float(speed_scale)
        self._steps = list(steps)
        for i, s in enumerate(self._steps):
            if s.label not in LABELS:
                raise ValueError(f"steps[{i}].label must be one of {LABELS}, got {s.label!r}")
            if s.label in ("pregrasp", "approach", "home") and s.target is None:
                raise ValueError(f"steps[{i}] ({s.label}) needs a target")
            if s.valve >= num_valves:
                raise ValueError(f"steps[{i}].valve {s.valve} >= num_valves {num_valves}")
        self._targets = [
            None if s.target is None else pose_of(pose_vector(s.target)) for s in self._steps
        ]
        self._label = np.array([LABELS.index(s.label) for s in self._steps], dtype=int)
        self.num_waypoints = len(self._steps)
        self._X_LW = X_LW
        self._R_LW = X_LW.rotation()
        self._perception = CameraPerception(camera, seed)
        self._look_delay = self._perception.look_delay
        self._num_valves = int(num_valves)

        self._pose_in = self.DeclareVectorInputPort("ee_pose", 7)
        self._vel_in = self.DeclareVectorInputPort("ee_velocity", 6)
        self._obs_in = self.DeclareVectorInputPort("observation", 8 + 2 * self._num_valves)
        x0 = np.zeros(_NX)
        x0[_P0] = x0[_G] = x0[_GCLOSE] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        x0[_W0] = x0[_WG] = params.initial_gripper_width
        self._xd = self.DeclareDiscreteState(x0)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(params.update_period, 0.0, self._update)

        self._target = self.DeclareCacheEntry(
            description="hand target",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(TARGET_SIZE)),
                calc=self._calc_target,
            ),
            prerequisites_of_calc={self.time_ticket(), self.discrete_state_ticket(self._xd)},
        )
        self._hand = HandSpring(
            self, end_effector_frame, self._target, self._pose_in, self._vel_in, params
        )
        self._hand.declare_target_ports(self)
        declare_progress_ports(self, self._xd, _IDX, _DONE)

    # ----- what a run reports -----
    def is_done(self, context) -> bool:
        return bool(context.get_discrete_state(self._xd).GetAtIndex(_DONE))

    def timeouts(self, context) -> int:
        """Steps given up (corrections or re-grasps exhausted)."""
        return int(context.get_discrete_state(self._xd).GetAtIndex(_TIMEOUTS))

    def corrections(self, context) -> int:
        """Corrective sub-movements made (movements after a step's first)."""
        return int(context.get_discrete_state(self._xd).GetAtIndex(_CORR))

    def regrasps(self, context) -> int:
        """Grasps that missed and were tried again."""
        return int(context.get_discrete_state(self._xd).GetAtIndex(_RETRIES))

    def looks(self, context) -> int:
        return int(context.get_discrete_state(self._xd).GetAtIndex(_NLOOK))

    # ----- step logic -----
    def _initialize(self, context, discrete_state) -> None:
        x = discrete_state.get_mutable_vector(self._xd).get_mutable_value()
        x[:] = 0.0
        x[_P0] = x[_G] = x[_GCLOSE] = self._pose_in.Eval(context)
        x[_W0] = x[_WG] = self._params.initial_gripper_width
        x[_T_SEG] = context.get_time()
        if self.num_waypoints == 0:
            x[_DONE] = 1.0
        else:
            self._enter(x, 0, context.get_time())

    def _move(self, x, goal: np.ndarray, width: float, duration: float, after: float, t) -> None:
        x[_P0] = x[_G]
        x[_W0] = x[_WG]
        x[_G] = goal
        x[_WG] = width
        x[_DUR] = duration
        x[_T_SEG] = t
        x[_PHASE] = _MOVING
        x[_AFTER] = after

    def _wait(self, x, seconds: float, then: float, t) -> None:
        x[_PHASE] = _WAITING
        x[_AFTER] = then
        x[_T_WAIT] = t + seconds

    def _enter(self, x, i: int, t) -> None:
        """Start step ``i`` (or finish the plan)."""
        if i >= self.num_waypoints:
            x[_IDX] = self.num_waypoints
            x[_P0] = x[_G]
            x[_W0] = x[_WG]
            x[_DONE] = 1.0
            return
        x[_IDX] = i
        x[_NMOVE] = 0.0
        s = self._steps[i]
        label = self._label[i]
        G = pose_of(x[_G])
        if label in _ALIGN:
            # Look first: plan the first movement from what the video shows.
            x[_WG] = x[_W0] = s.gripper_width
            self._wait(x, self._look_delay, _LOOK_ALIGN, t)
        elif s.label == "close":
            x[_GCLOSE] = x[_G]
            self._move(x, x[_G].copy(), s.gripper_width, s.duration_s, _LOOK_GRASP, t)
        elif s.label == "turn":
            X = pose_of(x[_GCLOSE]).multiply(
                RigidTransform(RotationMatrix.MakeZRotation(-s.turn_rad), np.zeros(3))
            )
            self._move(x, pose_vector(X), s.gripper_width, s.duration_s, _ADVANCE, t)
        elif s.label == "open":
            self._move(x, x[_G].copy(), s.gripper_width, s.duration_s, _ADVANCE, t)
        elif s.label == "retreat":
            X = G.multiply(RigidTransform([0.0, 0.0, -s.retreat_m]))
            self._move(x, pose_vector(X), s.gripper_width, s.duration_s, _ADVANCE, t)
        else:  # home
            self._move(x, pose_vector(self._targets[i]), s.gripper_width, s.duration_s, _ADVANCE, t)

    def _look(self, x) -> int:
        """The index of a new look (it seeds the look's perception error)."""
        look = int(x[_NLOOK])
        x[_NLOOK] += 1
        return look

    def _look_align(self, x, i: int, t, obs) -> None:
        s = self._steps[i]
        err_p, R_err, angle = self._perception.offset(obs[:7], self._targets[i], self._look(x))
        if np.linalg.norm(err_p) <= s.position_tolerance and angle <= s.angle_tolerance:
            self._wait(x, s.hold_s, _ADVANCE, t)
            return
        if x[_NMOVE] > self._camera.max_corrections:
            x[_TIMEOUTS] += 1
            self._enter(x, i + 1, t)
            return
        # Move the hand by the offset seen, carried into the local world.
        G = pose_of(x[_G])
        R_L = self._R_LW.multiply(R_err).multiply(self._R_LW.inverse())
        goal = RigidTransform(
            R_L.multiply(G.rotation()), G.translation() + self._R_LW.multiply(err_p)
        )
        first = x[_NMOVE] == 0
        if not first:
            x[_CORR] += 1
        x[_NMOVE] += 1
        duration = s.duration_s if first else self._camera.correction_s / self._speed
        self._move(x, pose_vector(goal), s.gripper_width, duration, _LOOK_ALIGN, t)

    def _look_grasp(self, x, i: int, t, obs) -> None:
        s = self._steps[i]
        width = obs[7]
        if width >= self._camera.miss_width_m:
            self._wait(x, 0.0, _ADVANCE, t)
            return
        # The fingers closed on nothing: open, and do this valve again from its pre-grasp.
        x[_MISSES] += 1
        if x[_RETRY] >= self._camera.max_retries:
            x[_TIMEOUTS] += 1
            self._wait(x, 0.0, _ADVANCE, t)
            return
        x[_RETRY] += 1
        x[_RETRIES] += 1
        open_w = self._params.initial_gripper_width
        self._move(x, x[_G].copy(), open_w, s.duration_s, _RESTART, t)

    def _look_turn(self, x, i: int, t, obs) -> None:
        s = self._steps[i]
        seen = self._perception.valve_angle(obs[8 + 2 * s.valve], self._look(x))
        shortfall = s.turn_rad - seen
        if shortfall <= np.deg2rad(self._camera.turn_tolerance_deg):
            self._enter(x, i + 1, t)
            return
        if x[_NMOVE] >= self._camera.max_corrections:
            x[_TIMEOUTS] += 1
            self._enter(x, i + 1, t)
            return
        x[_NMOVE] += 1
        x[_CORR] += 1
        X = pose_of(x[_G]).multiply(
            RigidTransform(RotationMatrix.MakeZRotation(-shortfall), np.zeros(3))
        )
        self._move(
            x,
            pose_vector(X),
            s.gripper_width,
            self._camera.correction_s / self._speed,
            _LOOK_TURN,
            t,
        )

    def _update(self, context, discrete_state) -> None:
        x = discrete_state.get_mutable_vector(self._xd).get_mutable_value()
        if x[_DONE]:
            return
        t = context.get_time()
        i = int(x[_IDX])
        s = self._steps[i]
        if x[_PHASE] == _MOVING:
            if t - x[_T_SEG] < x[_DUR] - 1e-9:
                return
            after = x[_AFTER]
            if after == _LOOK_ALIGN or after == _LOOK_TURN:
                settle = s.hold_s if after == _LOOK_TURN else 0.0
                self._wait(x, settle + self._look_delay, after, t)
            elif after == _LOOK_GRASP:
                self._wait(x, s.hold_s + self._look_delay, after, t)
            elif after == _RESTART:  # x[_RETRY] counts on until the next valve
                self._enter(x, s.first_step, t)
            elif s.label == "turn" and s.last_turn:
                self._wait(x, s.hold_s + self._look_delay, _LOOK_TURN, t)
            else:
                self._wait(x, s.hold_s, _ADVANCE, t)
            return
        if t < x[_T_WAIT] - 1e-9:
            return
        after = x[_AFTER]
        if after in (_LOOK_ALIGN, _LOOK_GRASP, _LOOK_TURN):
            obs = self._obs_in.Eval(context)
            look = {_LOOK_ALIGN: self._look_align, _LOOK_GRASP: self._look_grasp}
            look.get(after, self._look_turn)(x, i, t, obs)
        else:
            nxt = i + 1
            if nxt < self.num_waypoints and self._steps[nxt].first_step != s.first_step:
                x[_RETRY] = 0.0  # a new valve
            self._enter(x, nxt, t)

    # ----- continuous outputs -----
    def _calc_target(self, context, value) -> None:
        x = context.get_discrete_state(self._xd).get_value()
        min_jerk_target(
            x[_P0],
            x[_W0],
            x[_T_SEG],
            x[_DONE],
            x[_G],
            x[_DUR],
            x[_WG],
            context.get_time(),
            value.get_mutable_value(),
        )


__all__ = ["CameraOperator"]
