"""The operator's hand: a saturated spring-damper from a hand target to the end effector.

Every operator system (scripted, Meshcat, camera) holds the local end effector with the
same hand; :class:`HandSpring` declares it on the system (its wrench cache entry and the
``applied_spatial_force`` and ``wrench`` output ports) so that they share one
implementation. The hand's law is the compiled :func:`~._operator_kernels.hand_wrench`.
"""

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, ValueProducer

from drake_teleop.operators._kernels import hand_wrench
from drake_teleop.operators.scripted_config import OperatorParams

#: Length of a hand target: ``[p (3), q wxyz (4), w (3), v (3), gripper width (1)]``.
TARGET_SIZE = 14


class HandSpring:
    """Declares the hand's wrench on ``system`` (a LeafSystem under construction).

    Declares a ``hand wrench`` cache entry (:attr:`wrench`; its value's ``w`` is
    ``[torque, force]`` in the world frame at the end effector origin E) that depends only
    on the hand target cache entry and the two input ports, then the output ports

    * ``applied_spatial_force`` (abstract): ``list[ExternallyAppliedSpatialForce]`` for
      ``plant.get_applied_spatial_force_input_port()``;
    * ``wrench`` (6): that wrench, the paper's interaction force of the local robot,

    both computed from the cache entry (in that order, so the system's other output
    ports follow them). The wrench is
    ``f = K (p_t - p_WE) + D (v_t - v_WE)`` and
    ``tau = K_r theta_axis(q_t * conj(q_WE)) + D_r (w_t - w_WE)``, each saturated in norm.

    Args:
        system: the LeafSystem, inside its constructor.
        end_effector_frame: the frame E the hand holds; the force acts at its origin.
        target: the system's hand-target cache entry, a ``TARGET_SIZE`` numpy vector.
        pose_in: the ``ee_pose`` input port (7: ``[p_WE, q_WE]``).
        vel_in: the ``ee_velocity`` input port (6: ``[w_WE_W, v_WE_W]``).
        params: the hand's impedance and saturation.
    """

    def __init__(self, system, end_effector_frame, target, pose_in, vel_in, params):
        self._gains = operator_gains(params)
        self._target, self._pose_in, self._vel_in = target, pose_in, vel_in
        body_index = end_effector_frame.body().index()
        p_BoEo_B = end_effector_frame.GetFixedPoseInBodyFrame().translation().copy()

        def allocate() -> AbstractValue:
            force = ExternallyAppliedSpatialForce()
            force.body_index = body_index
            force.p_BoBq_B = p_BoEo_B
            return Value[object](_Wrench(np.zeros(6), [force]))

        # One cache entry for both outputs, each context with its own force object of which
        # only the spatial force changes: at 1 kHz, a new ExternallyAppliedSpatialForce per
        # step, or a second cache entry, would cost as much as the wrench itself.
        self.wrench = system.DeclareCacheEntry(
            description="hand wrench",
            value_producer=ValueProducer(allocate=allocate, calc=self._calc_wrench),
            prerequisites_of_calc={target.ticket(), pose_in.ticket(), vel_in.ticket()},
        )
        self.applied_force_port = system.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            lambda c, o: o.set_value(self.wrench.Eval(c).forces),
            prerequisites_of_calc={self.wrench.ticket()},
        )
        self.wrench_port = system.DeclareVectorOutputPort(
            "wrench",
            BasicVector(6),
            lambda c, o: o.SetFromVector(self.wrench.Eval(c).w),
            prerequisites_of_calc={self.wrench.ticket()},
        )

    def declare_target_ports(self, system, *, width: bool = True) -> None:
        """The ``hand_target`` output (7: the target pose) and, with ``width``, the
        ``gripper_width`` output (1: the target's last entry), both read from the target."""
        target = self._target
        if width:
            system.DeclareVectorOutputPort(
                "gripper_width",
                BasicVector(1),
                lambda c, o: o.SetAtIndex(0, target.Eval(c)[TARGET_SIZE - 1]),
                prerequisites_of_calc={target.ticket()},
            )
        system.DeclareVectorOutputPort(
            "hand_target",
            BasicVector(7),
            lambda c, o: o.SetFromVector(target.Eval(c)[:7]),
            prerequisites_of_calc={target.ticket()},
        )

    def _calc_wrench(self, context, value) -> None:
        v = value.get_mutable_value()
        hand_wrench(
            self._target.Eval(context),
            self._pose_in.Eval(context),
            self._vel_in.Eval(context),
            self._gains,
            v.w,
        )
        v.forces[0].F_Bq_W = SpatialForce(v.w)


class _Wrench:
    """The hand wrench cache entry's value.

    Attributes:
        w: ``[torque, force]`` (world frame, at E).
        forces: ``[ExternallyAppliedSpatialForce]`` of ``w`` on E's body, at E.
    """

    __slots__ = ("forces", "w")

    def __init__(self, w: np.ndarray, forces: list):
        self.w, self.forces = w, forces


def declare_progress_ports(system, state, i_waypoint: int, i_done: int) -> None:
    """A script-following operator's ``waypoint_index`` and ``done`` outputs (1 each):
    entries ``i_waypoint`` and ``i_done`` of its discrete state group ``state``."""
    deps = {system.discrete_state_ticket(state)}
    for name, i in (("waypoint_index", i_waypoint), ("done", i_done)):
        system.DeclareVectorOutputPort(
            name,
            BasicVector(1),
            lambda c, o, i=i: o.SetAtIndex(0, c.get_discrete_state(state).GetAtIndex(i)),
            prerequisites_of_calc=deps,
        )


def operator_wrench(
    target_pose, ee_pose, ee_velocity, params: OperatorParams, target_velocity=None
) -> np.ndarray:
    """The operator's saturated spring-damper wrench ``[torque, force]`` (world frame, at
    the end effector origin) pulling the end effector toward a hand target.

    The law of :class:`HandSpring`, as a function (e.g. to check a run's logged wrench).

    Args:
        target_pose: the hand target ``[p (3), q wxyz (4)]``.
        ee_pose: the end effector's measured pose ``[p_WE, q_WE]``.
        ee_velocity: its spatial velocity ``[w_WE_W, v_WE_W]``.
        params: the hand's impedance and saturation.
        target_velocity: the hand target's ``[w, v]`` (default: at rest).
    """
    tgt = np.zeros(TARGET_SIZE)
    tgt[:7] = target_pose
    if target_velocity is not None:
        tgt[7:13] = target_velocity
    out = np.empty(6)
    hand_wrench(
        tgt, np.asarray(ee_pose, float), np.asarray(ee_velocity, float), operator_gains(params), out
    )
    return out


def operator_gains(params: OperatorParams) -> np.ndarray:
    """``[K, D, K_r, D_r, f_max, tau_max]``: the gains vector of the hand-wrench kernel."""
    return np.array(
        [
            params.stiffness,
            params.damping,
            params.rot_stiffness,
            params.rot_damping,
            params.max_force,
            params.max_torque,
        ]
    )


__all__ = [
    "TARGET_SIZE",
    "HandSpring",
    "declare_progress_ports",
    "operator_gains",
    "operator_wrench",
]
