"""The paper's Cartesian impedance controller (Section VII) as a Drake LeafSystem."""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.

from dataclasses import dataclass

import numba
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer


@dataclass
class ImpedanceGains:
    """Diagonal Cartesian impedance gains (the same value on the three axes).

    The defaults are the paper's remote-robot gains; the local robot uses them scaled by
    ``0.1`` (:meth:`scaled`). ``kpr`` multiplies the paper's quaternion log, which is *half*
    the rotation angle times the axis, so the rotational stiffness per radian of rotation
    is ``kpr / 2``.

    Attributes:
        kp: translational stiffness ``K_p`` (N/m).
        kv: translational damping ``K_v`` (N s/m).
        kpr: rotational stiffness ``K_pr`` (Nm per unit of ``log``).
        kvr: rotational damping ``K_vr`` (Nm s/rad).
    """

    kp: float = 600.0
    kv: float = 20.0
    kpr: float = 30.0
    kvr: float = 2.0

    def scaled(self, scale: float) -> "ImpedanceGains":
        """All four gains multiplied by ``scale`` (the paper's local-robot factor is 0.1)."""
        return ImpedanceGains(self.kp * scale, self.kv * scale, self.kpr * scale, self.kvr * scale)

    def validate(self) -> None:
        for name in ("kp", "kv", "kpr", "kvr"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"impedance gain {name} must be finite and >= 0, got {v!r}")


#: The end effector's origin in its own frame (read-only: shared by every context).
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


@numba.njit(cache=True, fastmath=False)
def _impedance_torque(J, comp, q, v, pose, V, pd, Vd, gains, q_nom, kn, dn, dj, tau_max, out):
    """The control law on plain arrays (compiled: this runs at 1 kHz per robot).

    ``gains = [kp, kv, kpr, kvr]``; ``J`` is ``6 x n`` with rows ``[w; v]``; the result,
    saturated at ``tau_max``, is written into ``out``.
    """
    kp, kv, kpr, kvr = gains[0], gains[1], gains[2], gains[3]
    # Rotation error e = qd * conj(q) and the paper's log of it (half angle times axis).
    dw, dx, dy, dz = pd[3], pd[4], pd[5], pd[6]
    w, x, y, z = pose[3], pose[4], pose[5], pose[6]
    ew = dw * w + dx * x + dy * y + dz * z
    ex = -dw * x + dx * w - dy * z + dz * y
    ey = -dw * y + dx * z + dy * w - dz * x
    ez = -dw * z - dx * y + dy * x + dz * w
    if ew < 0.0:  # q and -q are one rotation: take the short way round
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    nrm = np.sqrt(ex * ex + ey * ey + ez * ez)
    sc = np.arctan2(nrm, ew) / nrm if nrm > 1e-12 else 1.0
    f = np.empty(6)  # Drake's spatial force order: [torque; force]
    f[0] = kpr * ex * sc + kvr * (Vd[0] - V[0])
    f[1] = kpr * ey * sc + kvr * (Vd[1] - V[1])
    f[2] = kpr * ez * sc + kvr * (Vd[2] - V[2])
    for i in range(3):
        f[3 + i] = kp * (pd[i] - pose[i]) + kv * (Vd[3 + i] - V[3 + i])
    n = J.shape[1]
    tau0 = np.empty(n)
    for j in range(n):
        tau0[j] = kn * (q_nom[j] - q[j]) - dn * v[j]
    # Null-space projection N^T tau0 = tau0 - J^T (J J^T)^-1 J tau0 (regularised).
    JJt = J @ J.T
    for i in range(6):
        JJt[i, i] += 1e-6
    y6 = np.linalg.solve(JJt, J @ tau0)
    tau = comp + J.T @ (f - y6) + tau0
    for j in range(n):
        out[j] = min(max(tau[j] - dj * v[j], -tau_max[j]), tau_max[j])


class CartesianImpedanceController(LeafSystem):
    """``tau = g(theta) + c(theta, dtheta) + J^T f + tau_null``, saturated at the limits.

    ``f = [K_p (x_d - x) + K_v (dx_d - dx); K_pr log(q_d * conj(q)) + K_vr (w_d - w)]`` is the
    paper's Cartesian force (force first, then torque, in the world frame); ``J`` the
    end effector's spatial velocity Jacobian in the world frame. A weak joint-space posture
    spring ``K_n (q_nominal - theta) - D_n dtheta``, projected into the null space of ``J``
    with ``N^T = I - J^T (J J^T)^-1 J``, keeps the redundant joint from drifting without
    acting on the end effector; it exists only for a redundant arm (more than 6 joints,
    e.g. the Panda's 7): with 6 joints the null space is empty and the term is left out
    (``K_n = D_n = 0``, whatever is passed). An optional unprojected joint damping ``D_j``
    models joint friction (see ``joint_damping``).

    Kinematics and dynamics are evaluated in a context of ``plant`` that lives in a cache
    entry of this system (as in Drake's ``InverseDynamics``): every context of the diagram
    allocates its own, so two simulators of one diagram never share it. The arm's state is
    set in it from ``arm_state``; the other model instances stay at their defaults (the
    fingers' few grams of position-dependent inertia are neglected).

    .. pydrake_system::

        name: CartesianImpedanceController
        input_ports:
        - arm_state
        - desired_pose
        - desired_velocity
        output_ports:
        - actuation
        - ee_pose
        - ee_velocity

    Ports:
        arm_state (2n): ``[theta, dtheta]`` of the arm instance, e.g. from
            ``plant.get_state_output_port(arm_instance)``.
        desired_pose (7): ``[p_WEd, q_WEd]``.
        desired_velocity (6): ``[w_WEd_W, v_WEd_W]``.
        actuation (n): joint torques for ``plant.get_actuation_input_port(arm_instance)``.
        ee_pose (7): measured ``[p_WE, q_WE]``; depends on ``arm_state`` only.
        ee_velocity (6): measured ``[w_WE_W, v_WE_W]``; depends on ``arm_state`` only.

    Args:
        plant: the finalized MultibodyPlant the arm lives in.
        model_instance: the arm's model instance (its actuators, in order, drive its joints).
        end_effector_frame: the frame E whose pose is controlled.
        gains: the Cartesian gains.
        nullspace_stiffness: ``K_n`` (Nm/rad) of the posture spring (redundant arms only).
        nullspace_damping: ``D_n`` (Nm s/rad); default ``2 sqrt(K_n)`` (redundant only).
        joint_damping: viscous joint damping ``D_j`` (Nm s/rad), *not* projected:
            ``tau -= D_j dtheta``. It stands in for the real Panda's joint friction, which
            our model lacks; with the paper's ``K_vr = 2`` and no friction the end effector's
            tilt mode rings (period about 1.4 s, decaying only about 3x per period), and
            an 8 cm step is still 3 mm off after 2 s; 1 Nm s/rad settles it to 0.1 mm.
            0 (the default) is the paper's law exactly.
        q_nominal: posture the null-space spring pulls to; default the arm's default
            positions in ``plant``.
        torque_limits: per-joint limits (Nm); default the actuators' effort limits in the
            model (an actuator without a finite one is an error: pass ``torque_limits``).
    """

    def __init__(
        self,
        plant,
        model_instance: ModelInstanceIndex,
        end_effector_frame: Frame,
        gains: ImpedanceGains | None = None,
        *,
        nullspace_stiffness: float = 2.0,
        nullspace_damping: float | None = None,
        joint_damping: float = 0.0,
        q_nominal=None,
        torque_limits=None,
    ):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("CartesianImpedanceController needs a finalized plant")
        gains = ImpedanceGains() if gains is None else gains
        gains.validate()
        self._gains = gains
        self._plant = plant
        self._instance = model_instance
        self._frame = end_effector_frame
        self._world = plant.world_frame()
        n = plant.num_positions(model_instance)
        if plant.num_velocities(model_instance) != n:
            raise ValueError("the arm instance must have as many velocities as positions")
        if n < 6:
            raise ValueError(
                f"the arm instance has {n} joints; tracking a 6-D pose needs at least 6"
            )
        self._n = n
        actuators = [
            plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(model_instance)
        ]
        if len(actuators) != n:
            raise ValueError(f"the arm instance has {n} joints but {len(actuators)} actuators")
        # Column indices of this arm's velocities in the full plant's Jacobian.
        self._v_idx = plant.GetVelocitiesFromArray(
            model_instance, np.arange(plant.num_velocities(), dtype=float)
        ).astype(int)
        first = int(self._v_idx[0])
        contiguous = np.array_equal(self._v_idx, np.arange(first, first + n))
        # A slice is a cheap view; fancy indexing copies (this runs at 1 kHz).
        self._v_cols = slice(first, first + n) if contiguous else self._v_idx

        if torque_limits is None:
            torque_limits = [a.effort_limit() for a in actuators]
            unlimited = [a.name() for a in actuators if not np.isfinite(a.effort_limit())]
            if unlimited:
                raise ValueError(
                    f"actuator {unlimited[0]!r} has no finite effort limit in the model; "
                    "pass torque_limits"
                )
        self._tau_max = np.asarray(torque_limits, dtype=float)
        if self._tau_max.shape != (n,) or (self._tau_max <= 0).any():
            raise ValueError(f"torque_limits must be {n} positive numbers; got {torque_limits}")

        if q_nominal is None:
            q_nominal = plant.GetPositions(plant.CreateDefaultContext(), model_instance)
        self._q_nom = np.asarray(q_nominal, dtype=float)
        if self._q_nom.shape != (n,) or not np.isfinite(self._q_nom).all():
            raise ValueError(f"q_nominal must be {n} finite joint positions; got {q_nominal}")
        if nullspace_stiffness < 0 or not np.isfinite(nullspace_stiffness):
            raise ValueError(f"nullspace_stiffness must be >= 0, got {nullspace_stiffness}")
        self._kn = float(nullspace_stiffness)
        self._dn = (
            2.0 * np.sqrt(self._kn) if nullspace_damping is None else float(nullspace_damping)
        )
        if n == 6:  # no null space: J is square, N^T = 0 up to the regularisation
            self._kn = self._dn = 0.0
        if joint_damping < 0 or not np.isfinite(joint_damping):
            raise ValueError(f"joint_damping must be >= 0, got {joint_damping}")
        self._dj = float(joint_damping)
        self._gain_vec = np.array([gains.kp, gains.kv, gains.kpr, gains.kvr])

        self._state_in = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._pose_d_in = self.DeclareVectorInputPort("desired_pose", 7)
        self._vel_d_in = self.DeclareVectorInputPort("desired_velocity", 6)
        # Kinematics and dynamics terms of the measured state: computed once per step and
        # shared by the three outputs. The value also holds the plant context they are
        # evaluated in; `allocate` runs once per context of the diagram, so each context
        # has its own plant context.
        self._kin = self.DeclareCacheEntry(
            description="arm kinematics and dynamics",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(_Kinematics(plant.CreateDefaultContext())),
                calc=self._calc_kinematics,
            ),
            prerequisites_of_calc={self._state_in.ticket()},
        )
        kin = {self._kin.ticket()}
        self._act_out = self.DeclareVectorOutputPort(
            "actuation",
            BasicVector(n),
            self._calc_actuation,
            prerequisites_of_calc={
                self._kin.ticket(),
                self._pose_d_in.ticket(),
                self._vel_d_in.ticket(),
            },
        )
        self._pose_out = self.DeclareVectorOutputPort(
            "ee_pose", BasicVector(7), self._calc_pose, prerequisites_of_calc=kin
        )
        self._vel_out = self.DeclareVectorOutputPort(
            "ee_velocity", BasicVector(6), self._calc_velocity, prerequisites_of_calc=kin
        )

    @property
    def gains(self) -> ImpedanceGains:
        return self._gains

    @property
    def torque_limits(self) -> np.ndarray:
        return self._tau_max.copy()

    def law_parameters(self) -> dict:
        """The law's parameters as the compiled kernel takes them (for
        :class:`~drake_teleop.control.arm_stack.ArmControlStack`): ``gains`` (``[kp, kv,
        kpr, kvr]``), ``q_nom``, ``kn``, ``dn``, ``dj``, ``tau_max``."""
        return {
            "gains": self._gain_vec.copy(),
            "q_nom": self._q_nom.copy(),
            "kn": self._kn,
            "dn": self._dn,
            "dj": self._dj,
            "tau_max": self._tau_max.copy(),
        }

    def _calc_kinematics(self, context, value) -> None:
        k = value.get_mutable_value()
        x = self._state_in.Eval(context)
        plant, ctx, cols = self._plant, k.plant_context, self._v_cols
        plant.SetPositionsAndVelocities(ctx, self._instance, x)
        X_WE = self._frame.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._frame, _ZERO3, self._world, self._world
        )[:, cols]
        # M dv + C v = tau_g + tau, so compensation is C v - tau_g.
        k.comp = (plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx))[cols]
        k.q = x[: self._n]
        k.v = x[self._n :]
        k.pose[:3] = X_WE.translation()
        k.pose[3:] = X_WE.rotation().ToQuaternion().wxyz()
        k.V = J @ k.v
        k.J = J

    def _calc_actuation(self, context, output) -> None:
        k = self._kin.Eval(context)
        # The compiled law writes straight into the output vector (no scratch buffer).
        _impedance_torque(
            k.J,
            k.comp,
            k.q,
            k.v,
            k.pose,
            k.V,
            self._pose_d_in.Eval(context),
            self._vel_d_in.Eval(context),
            self._gain_vec,
            self._q_nom,
            self._kn,
            self._dn,
            self._dj,
            self._tau_max,
            output.get_mutable_value(),
        )

    def _calc_pose(self, context, output) -> None:
        output.SetFromVector(self._kin.Eval(context).pose)

    def _calc_velocity(self, context, output) -> None:
        output.SetFromVector(self._kin.Eval(context).V)


class _Kinematics:
    """Per-state quantities shared by the controller's outputs (one per context).

    Attributes:
        plant_context: the plant context they are evaluated in; a cloned diagram context
            deep-copies it (``Context.__deepcopy__`` clones).
        q, v: the arm's joint positions and velocities.
        pose: ``[p_WE, q_WE]``.
        V: ``[w_WE_W, v_WE_W]``.
        J: the ``6 x n`` spatial velocity Jacobian of E in W, arm columns only.
        comp: ``C v - tau_g`` on the arm's joints.
    """

    __slots__ = ("plant_context", "q", "v", "pose", "V", "J", "comp")

    def __init__(self, plant_context):
        self.plant_context = plant_context
        self.q = np.zeros(0)
        self.v = np.zeros(0)
        self.pose = np.zeros(7)
        self.V = np.zeros(6)
        self.J = np.zeros((6, 0))
        self.comp = np.zeros(0)
