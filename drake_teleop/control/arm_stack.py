"""One arm's control stack, the impedance controller and its torque guard, as one Drake
LeafSystem evaluated by compiled code (:class:`ArmControlStack`)."""

from pathlib import Path

import numpy as np
from numba import njit
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

from drake_teleop.control.arm_model import ArmModel
from drake_teleop.control.impedance import CartesianImpedanceController, _impedance_torque
from drake_teleop.control.torque_guard import TorqueGuard, _guard_torque
from drake_teleop.mappings.iterative._fit_kernels import drop_stale_cache

# Numba checks a cached function against its own file only: _stack_torque compiles the
# laws of impedance.py and torque_guard.py into its cache, so drop it when they are newer.
_HERE = Path(__file__)
for _helper in ("impedance.py", "torque_guard.py"):
    drop_stale_cache(_HERE, _HERE.with_name(_helper), _HERE.parent / "__pycache__")


@njit(cache=True)
def _stack_torque(
    J, comp, q, v, pose, V, pd, Vd, gains, q_nom, kn, dn, dj, tau_max, x, lo, hi, k, d, prev,
    step, walls, tau, out,
):  # fmt: skip
    """The impedance law into ``tau``, then the torque guard of ``tau`` into ``out``."""
    _impedance_torque(J, comp, q, v, pose, V, pd, Vd, gains, q_nom, kn, dn, dj, tau_max, tau)
    _guard_torque(tau, x, q.shape[0], lo, hi, k, d, tau_max, prev, step, walls, out)


class ArmControlStack(LeafSystem):
    """:class:`~drake_teleop.control.impedance.CartesianImpedanceController` and
    :class:`~drake_teleop.control.torque_guard.TorqueGuard` of one arm in one system: the
    same laws (the same compiled code), with the kinematics and dynamics terms from
    :class:`~drake_teleop.control.arm_model.ArmModel` (Drake's to about 1e-13) instead of
    the plant's, so that a step costs one compiled call for the terms and one for both
    laws.

    ``tau = g + C v + J^T f + tau_null`` (saturated) is ``actuation``;
    ``guarded_actuation`` is the guard's output of it (discrete state: the previous step's
    guarded torque, stored every ``dt`` by an unrestricted update, as the guard does), or
    ``actuation`` itself without a guard.

    .. pydrake_system::

        name: ArmControlStack
        input_ports:
        - arm_state
        - desired_pose
        - desired_velocity
        output_ports:
        - actuation
        - guarded_actuation
        - ee_pose
        - ee_velocity

    Ports:
        arm_state (2n): ``[theta, dtheta]`` of the arm instance.
        desired_pose (7): ``[p_WEd, q_WEd]``.
        desired_velocity (6): ``[w_WEd_W, v_WEd_W]``.
        actuation (n): the controller's torques (before the guard).
        guarded_actuation (n): for the plant.
        ee_pose (7): measured ``[p_WE, q_WE]``; depends on ``arm_state`` only.
        ee_velocity (6): measured ``[w_WE_W, v_WE_W]``; depends on ``arm_state`` only.

    Args:
        plant, model_instance, end_effector_frame, gains, **controller: as
            :class:`CartesianImpedanceController`'s (the other joints of ``plant`` stay at
            their default positions, as there).
        guard: :class:`TorqueGuard`'s arguments (``dt``, ``q_lower``, ``q_upper``,
            ``rate_limit``, ``margin``, ``stiffness``, ``damping``; its ``tau_max`` is the
            controller's torque limits), or ``None``: no guard.
    """

    def __init__(
        self, plant, model_instance, end_effector_frame, gains=None, *, guard=None, **controller
    ):
        super().__init__()
        # The same validation and parameters as the two systems it stands for.
        ctrl = CartesianImpedanceController(
            plant, model_instance, end_effector_frame, gains, **controller
        )
        self._gains, self._tau_max = ctrl.gains, ctrl.torque_limits
        law = ctrl.law_parameters()
        n = len(self._tau_max)
        self._n = n
        self._model = ArmModel(plant, model_instance, end_effector_frame)
        if guard is None:
            # Walls off and no rate limit: the guard's kernel passes tau through.
            g = {
                "lo_zone": np.zeros(n),
                "hi_zone": np.zeros(n),
                "k": 0.0,
                "d": 0.0,
                "step": np.inf,
                "walls": False,
            }
            self._guarded = False
        else:
            g = TorqueGuard(
                guard["dt"],
                guard["q_lower"],
                guard["q_upper"],
                self._tau_max,
                rate_limit=guard["rate_limit"],
                margin=guard["margin"],
                stiffness=guard["stiffness"],
                damping=guard["damping"],
            ).law_parameters()
            self._guarded = True
        self._law = (law["gains"], law["q_nom"], law["kn"], law["dn"], law["dj"], self._tau_max)
        self._guard = (g["lo_zone"], g["hi_zone"], g["k"], g["d"])
        self._step, self._walls = float(g["step"]), bool(g["walls"])

        self._state_in = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._pose_d_in = self.DeclareVectorInputPort("desired_pose", 7)
        self._vel_d_in = self.DeclareVectorInputPort("desired_velocity", 6)
        self._kin = self.DeclareCacheEntry(
            description="arm kinematics and dynamics",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(_Terms(n)), calc=self._calc_terms
            ),
            prerequisites_of_calc={self._state_in.ticket()},
        )
        law_deps = {self._kin.ticket(), self._pose_d_in.ticket(), self._vel_d_in.ticket()}
        kin = {self._kin.ticket()}
        if self._guarded:
            # NaN: no previous torque yet (the first step is not rate limited).
            self._prev = self.DeclareDiscreteState(np.full(n, np.nan))
            self.DeclarePeriodicUnrestrictedUpdateEvent(float(guard["dt"]), 0.0, self._store)
            law_deps.add(self.discrete_state_ticket(self._prev))
        self._nan = np.full(n, np.nan)
        self._act_out = self.DeclareVectorOutputPort(
            "actuation", BasicVector(n), self._calc_actuation, prerequisites_of_calc=law_deps
        )
        self._guarded_out = self.DeclareVectorOutputPort(
            "guarded_actuation",
            BasicVector(n),
            self._calc_guarded,
            prerequisites_of_calc=law_deps | {self._state_in.ticket()},
        )
        self.DeclareVectorOutputPort(
            "ee_pose", BasicVector(7), self._calc_pose, prerequisites_of_calc=kin
        )
        self.DeclareVectorOutputPort(
            "ee_velocity", BasicVector(6), self._calc_velocity, prerequisites_of_calc=kin
        )

    @property
    def gains(self):
        return self._gains

    @property
    def torque_limits(self) -> np.ndarray:
        return self._tau_max.copy()

    @property
    def guarded(self) -> bool:
        """Whether the torque guard is in the stack."""
        return self._guarded

    def _calc_terms(self, context, value) -> None:
        t = value.get_mutable_value()
        t.x[:] = self._state_in.Eval(context)
        self._model.terms(t.q, t.v, t.pose, t.J, t.V, t.comp)

    def _torques(self, context, tau, out) -> None:
        t = self._kin.Eval(context)
        prev = context.get_discrete_state(self._prev).get_value() if self._guarded else self._nan
        _stack_torque(
            t.J,
            t.comp,
            t.q,
            t.v,
            t.pose,
            t.V,
            self._pose_d_in.Eval(context),
            self._vel_d_in.Eval(context),
            *self._law,
            t.x,
            *self._guard,
            prev,
            self._step,
            self._walls,
            tau,
            out,
        )

    def _calc_actuation(self, context, output) -> None:
        self._torques(context, output.get_mutable_value(), np.empty(self._n))

    def _calc_guarded(self, context, output) -> None:
        self._torques(context, np.empty(self._n), output.get_mutable_value())

    def _calc_pose(self, context, output) -> None:
        output.SetFromVector(self._kin.Eval(context).pose)

    def _calc_velocity(self, context, output) -> None:
        output.SetFromVector(self._kin.Eval(context).V)

    def _store(self, context, state) -> EventStatus:
        state.get_mutable_discrete_state(self._prev).SetFromVector(self._guarded_out.Eval(context))
        return EventStatus.Succeeded()


class _Terms:
    """The measured state and its kinematics and dynamics terms (one per context).

    Attributes:
        x: ``[q, v]``; ``q`` and ``v`` are views of its halves.
        pose: ``[p_WE, q_WE]``.
        J: the ``6 x n`` spatial velocity Jacobian of E in W.
        V: ``[w_WE_W, v_WE_W]``.
        comp: ``C v - tau_g``.
    """

    __slots__ = ("x", "q", "v", "pose", "J", "V", "comp")

    def __init__(self, n: int):
        self.x = np.zeros(2 * n)
        self.q, self.v = self.x[:n], self.x[n:]
        self.pose = np.zeros(7)
        self.J = np.zeros((6, n))
        self.V = np.zeros(6)
        self.comp = np.zeros(n)

    def __deepcopy__(self, memo):
        # A cloned context's copy: q and v must stay views of its own x.
        other = _Terms(len(self.comp))
        for name in ("x", "pose", "J", "V", "comp"):
            getattr(other, name)[...] = getattr(self, name)
        return other


__all__ = ["ArmControlStack"]
