"""An arm's kinematics and dynamics as compiled code (:mod:`._arm_kernels`), with its
tables read once from a ``MultibodyPlant``."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import Frame, ModelInstanceIndex

from drake_teleop.control import _arm_kernels as K


class ArmModel:
    """The rigid-body model of one arm of a plant, evaluated without Drake.

    Joint axes, frame poses and inertias are read from ``plant`` at construction. Only the
    arm's joints move: every other joint (welds, the fingers of a hand) stays at its
    position in ``plant``'s default context with zero velocity, and the bodies it carries
    are lumped into the arm link they hang from. With the other joints there, the results
    are Drake's for the arm's columns and rows (checked to 1e-10 in
    ``tests/test_arm_model.py``), which is how :class:`CartesianImpedanceController` uses
    its plant.

    Args:
        plant: a finalized MultibodyPlant.
        model_instance: the arm (revolute or prismatic joints, one per velocity).
        end_effector_frame: the frame E whose pose and Jacobian are computed.

    Raises:
        ValueError: the arm has a joint of another kind, or its links are not ordered
            base to tip.
    """

    def __init__(self, plant, model_instance: ModelInstanceIndex, end_effector_frame: Frame):
        if not plant.is_finalized():
            raise ValueError("ArmModel needs a finalized plant")
        ctx = plant.CreateDefaultContext()
        world = plant.world_body()
        joints = [plant.get_joint(j) for j in plant.GetJointIndices(model_instance)]
        joints = sorted(
            (j for j in joints if j.num_velocities() > 0), key=lambda j: j.velocity_start()
        )
        n = plant.num_velocities(model_instance)
        if sum(j.num_velocities() for j in joints) != n or any(
            j.num_velocities() != 1 or j.num_positions() != 1 for j in joints
        ):
            raise ValueError("ArmModel needs one position and velocity per arm joint")
        self.n = n
        link_of_joint = {j.index(): i for i, j in enumerate(joints)}
        inboard = {}
        for ji in plant.GetJointIndices():
            joint = plant.get_joint(ji)
            inboard[joint.child_body().index()] = joint

        def link_of(body) -> int:
            """The arm link ``body`` moves with (-1: the world)."""
            while body.index() != world.index():
                joint = inboard[body.index()]
                if joint.index() in link_of_joint:
                    return link_of_joint[joint.index()]
                body = joint.parent_body()
            return -1

        def pose_in(link: int, frame):
            base = world.body_frame() if link < 0 else joints[link].child_body().body_frame()
            X = plant.CalcRelativeTransform(ctx, base, frame)
            return X.rotation().matrix(), X.translation()

        self.parent = np.empty(n, dtype=np.int64)
        self.kind = np.empty(n, dtype=np.int64)
        self.axis = np.empty((n, 3))
        self.R_PF, self.p_PF = np.empty((n, 3, 3)), np.empty((n, 3))
        self.R_ML, self.p_ML = np.empty((n, 3, 3)), np.empty((n, 3))
        for i, joint in enumerate(joints):
            name = joint.type_name()
            if name == "revolute":
                self.kind[i], axis = K.REVOLUTE, joint.revolute_axis()
            elif name == "prismatic":
                self.kind[i], axis = K.PRISMATIC, joint.translation_axis()
            else:
                raise ValueError(f"ArmModel: joint {joint.name()!r} is {name}")
            self.axis[i] = axis / np.linalg.norm(axis)
            p = link_of(joint.parent_body())
            if p >= i:
                raise ValueError("ArmModel needs the arm's joints ordered base to tip")
            self.parent[i] = p
            self.R_PF[i], self.p_PF[i] = pose_in(p, joint.frame_on_parent())
            X_LM = joint.frame_on_child().GetFixedPoseInBodyFrame()
            X_ML = X_LM.inverse()
            self.R_ML[i], self.p_ML[i] = X_ML.rotation().matrix(), X_ML.translation()

        # Each link's lumped inertia, about its centre of mass, in the link frame.
        members = [[] for _ in range(n)]
        for bi in plant.GetBodyIndices(model_instance) + _other_bodies(plant, model_instance):
            link = link_of(plant.get_body(bi))
            if link >= 0:
                members[link].append(bi)
        self.mass = np.zeros(n)
        self.com = np.zeros((n, 3))
        self.I_cm = np.zeros((n, 3, 3))
        for i in range(n):
            if not members[i]:
                continue
            frame = joints[i].child_body().body_frame()
            M_LLo_L = plant.CalcSpatialInertia(ctx, frame, members[i])
            m = M_LLo_L.get_mass()
            self.mass[i] = m
            if m > 0:
                c = M_LLo_L.get_com()
                self.com[i] = c
                self.I_cm[i] = M_LLo_L.Shift(c).CalcRotationalInertia().CopyToFullMatrix3()

        actuated = {}
        for ai in plant.GetJointActuatorIndices(model_instance):
            a = plant.get_joint_actuator(ai)
            actuated[a.joint().index()] = a.default_reflected_inertia()
        self.reflected = np.array([actuated.get(j.index(), 0.0) for j in joints])

        link = link_of(end_effector_frame.body())
        if link < 0:
            raise ValueError("ArmModel: the end effector does not move with the arm")
        self.ee_link = link
        self.R_LE, self.p_LE = pose_in(link, end_effector_frame)
        self.chain = np.zeros(n, dtype=np.int64)
        while link >= 0:
            self.chain[link] = 1
            link = int(self.parent[link])
        self.gravity = np.array(plant.gravity_field().gravity_vector(), dtype=float)
        # Scratch of the kernels (one model per context that uses it).
        self._R_WL, self._p_WL, self._S = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 6))

    def _poses(self, q):
        K.link_poses(
            np.ascontiguousarray(q, dtype=float),
            self.parent,
            self.kind,
            self.axis,
            self.R_PF,
            self.p_PF,
            self.R_ML,
            self.p_ML,
            self._R_WL,
            self._p_WL,
            self._S,
        )

    def end_effector_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``(R_WE, p_WE)``."""
        self._poses(q)
        R, p = np.empty((3, 3)), np.empty(3)
        K.frame_pose(self._R_WL, self._p_WL, self.ee_link, self.R_LE, self.p_LE, R, p)
        return R, p

    def jacobian(self, q) -> np.ndarray:
        """The 6 x n spatial velocity Jacobian ``[w; v]`` of E's origin in the world."""
        R, p = self.end_effector_pose(q)
        J = np.empty((6, self.n))
        K.point_jacobian(self._S, self.chain, p, J)
        return J

    def inverse_dynamics(self, q, v, vdot, gravity: bool = True) -> np.ndarray:
        """``M vdot + C(q, v) v - tau_g(q)`` (without ``tau_g`` if not ``gravity``)."""
        self._poses(q)
        tau = np.empty(self.n)
        g = self.gravity if gravity else np.zeros(3)
        K.inverse_dynamics(
            self._R_WL,
            self._p_WL,
            self._S,
            self.parent,
            self.mass,
            self.com,
            self.I_cm,
            np.ascontiguousarray(v, dtype=float),
            np.ascontiguousarray(vdot, dtype=float),
            g,
            tau,
        )
        return tau

    def bias(self, q, v) -> np.ndarray:
        """``C(q, v) v`` (Drake's ``CalcBiasTerm``)."""
        return self.inverse_dynamics(q, v, np.zeros(self.n), gravity=False)

    def gravity_forces(self, q) -> np.ndarray:
        """``tau_g(q)`` (Drake's ``CalcGravityGeneralizedForces``)."""
        z = np.zeros(self.n)
        return -self.inverse_dynamics(q, z, z)

    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)`` (Drake's ``CalcMassMatrix``), reflected rotor inertias included."""
        self._poses(q)
        M = np.empty((self.n, self.n))
        K.mass_matrix(
            self._R_WL,
            self._p_WL,
            self._S,
            self.parent,
            self.mass,
            self.com,
            self.I_cm,
            self.reflected,
            M,
        )
        return M

    def terms(self, q, v, pose, J, V, comp) -> None:
        """The controller's terms in one compiled call (see ``_arm_kernels.arm_terms``),
        written into ``pose`` (7), ``J`` (6 x n), ``V`` (6) and ``comp`` (n)."""
        K.arm_terms(
            q,
            v,
            self.parent,
            self.kind,
            self.axis,
            self.R_PF,
            self.p_PF,
            self.R_ML,
            self.p_ML,
            self.mass,
            self.com,
            self.I_cm,
            self.chain,
            self.ee_link,
            self.R_LE,
            self.p_LE,
            self.gravity,
            self._R_WL,
            self._p_WL,
            self._S,
            pose,
            J,
            V,
            comp,
        )


def _other_bodies(plant, model_instance) -> list:
    """The bodies of the plant's other model instances (e.g. a hand welded to the arm)."""
    out = []
    for i in range(plant.num_model_instances()):
        mi = ModelInstanceIndex(i)
        if mi != model_instance:
            out.extend(plant.GetBodyIndices(mi))
    return out


__all__ = ["ArmModel"]
