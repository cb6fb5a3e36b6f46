"""Replaying a recorded episode: an operator that plays back the recorded hand target.

The recorded actions are the operator's hand target (pose) and gripper command at the
recording's rate. :class:`PlaybackOperator` holds the local end effector with the same
hand (:class:`~drake_teleop.operators.hand.HandSpring`, the same impedance) as the
operator that was recorded, its target a smooth interpolation of the recorded one (a
cubic spline through the samples, its derivative the target's velocity), so that the
re-simulated local robot, and through the mapping the remote one, follow the recorded
paths.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer
from scipy.interpolate import CubicSpline

from drake_teleop.operators.hand import TARGET_SIZE, HandSpring

__all__ = ["HandTargetTrajectory", "PlaybackOperator", "playback_operator_factory"]


class HandTargetTrajectory:
    """The recorded hand target as a function of time.

    Args:
        t: ``(N,)`` sample times (s), increasing.
        poses: ``(N, 7)`` target poses ``[p, q_wxyz]``.
        widths: ``(N,)`` gripper commands (m).

    Between samples the position and the quaternion's components follow not-a-knot
    cubic splines (the quaternion normalized, its sign made continuous first); the
    velocity is the splines' derivative; the gripper command is linear between samples.
    Before the first and after the last sample the target holds still there.
    """

    def __init__(self, t, poses, widths):
        t = np.asarray(t, float)
        poses = np.array(poses, float)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("a hand-target trajectory needs at least 2 increasing times")
        q = poses[:, 3:7]
        for i in range(1, len(q)):  # q and -q are one rotation: no flips between samples
            if np.dot(q[i], q[i - 1]) < 0:
                q[i] = -q[i]
        self.t = t
        self._p = CubicSpline(t, poses[:, :3])
        self._q = CubicSpline(t, q)
        self._dp = self._p.derivative()
        self._dq = self._q.derivative()
        self._widths = np.asarray(widths, float).reshape(-1)

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def target(self, time: float, out: np.ndarray) -> None:
        """Writes ``[p (3), q (4), w (3), v (3), width (1)]`` at ``time`` into ``out``."""
        s = min(max(time, self.t[0]), self.t[-1])
        moving = self.t[0] <= time <= self.t[-1]
        q = self._q(s)
        n = np.linalg.norm(q)
        q = q / n
        out[:3] = self._p(s)
        out[3:7] = q
        if moving:
            # w = 2 (dq/dt) q*: the vector part; dq of the unnormalized spline, whose
            # radial part only adds to the scalar part.
            dq = self._dq(s) / n
            w0, x0, y0, z0 = q
            a0, a1, a2, a3 = dq
            out[7:10] = 2.0 * np.array(
                [
                    -a0 * x0 + a1 * w0 - a2 * z0 + a3 * y0,
                    -a0 * y0 + a1 * z0 + a2 * w0 - a3 * x0,
                    -a0 * z0 - a1 * y0 + a2 * x0 + a3 * w0,
                ]
            )
            out[10:13] = self._dp(s)
        else:
            out[7:13] = 0.0
        out[13] = np.interp(time, self.t, self._widths)


class PlaybackOperator(LeafSystem):
    """The operator's hand, its target played back from a recording.

    .. pydrake_system::

        name: PlaybackOperator
        input_ports:
        - ee_pose
        - ee_velocity
        output_ports:
        - applied_spatial_force
        - wrench
        - gripper_width
        - hand_target
        - waypoint_index
        - done

    ``waypoint_index`` is 0 and ``done`` 1 from ``t_done`` on (the recorded trial's end
    of task), as the scripted operator it replaces reports them.

    Args:
        end_effector_frame: the local end-effector frame the hand holds.
        trajectory: the recorded :class:`HandTargetTrajectory`.
        params: the hand's impedance (the recorded operator's,
            ``BilateralTeleopConfig.operator``).
        t_done: when the recorded operator was done (s).
    """

    def __init__(self, end_effector_frame, trajectory: HandTargetTrajectory, params, t_done):
        super().__init__()
        self._trajectory = trajectory
        self._t_done = float(t_done)
        pose_in = self.DeclareVectorInputPort("ee_pose", 7)
        vel_in = self.DeclareVectorInputPort("ee_velocity", 6)
        self._target = self.DeclareCacheEntry(
            description="hand target",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(TARGET_SIZE)),
                calc=lambda c, v: trajectory.target(c.get_time(), v.get_mutable_value()),
            ),
            prerequisites_of_calc={self.time_ticket()},
        )
        self._hand = HandSpring(self, end_effector_frame, self._target, pose_in, vel_in, params)
        self._hand.declare_target_ports(self)
        self.DeclareVectorOutputPort(
            "waypoint_index",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, 0.0),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclareVectorOutputPort(
            "done",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, 1.0 if self.is_done(c) else 0.0),
            prerequisites_of_calc={self.time_ticket()},
        )

    def is_done(self, context) -> bool:
        return context.get_time() >= self._t_done - 1e-9

    def timeouts(self, context) -> int:
        del context
        return 0

    def wait_s(self, context) -> float:
        del context
        return 0.0


def playback_operator_factory(trajectory: HandTargetTrajectory, t_done: float):
    """``run_trial``'s ``make_operator``: ``callable(bilateral_config)`` giving the
    ``make(builder, wiring)`` that adds a :class:`PlaybackOperator` of ``trajectory`` on
    the local end effector, done at ``t_done``."""

    def operator_factory(bilateral_config):
        def make(builder, wiring):
            op = PlaybackOperator(
                wiring.robots["local"].end_effector_frame,
                trajectory,
                bilateral_config.operator,
                t_done,
            )
            builder.AddSystem(op)
            return op

        return make

    return operator_factory
