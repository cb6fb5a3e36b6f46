"""A box moving along a prescribed path in a plant, valves riding on it.

The box (the valve experiment's block) is a body on three joints, x and y prismatic and z
revolute, whose axes are those of the box's frame at t = 0 (``C0``); each joint has an
actuator under Drake's PD control, fed by :class:`BoxPathSource` with the path's
``[q, v]``. The moves are minimum-jerk in the joint coordinates ``q = (x, y, yaw)``:
``X_C0C(q) = Translation(x, y, 0) Rz(yaw)``, and a move of ``(dx, dy, dyaw)`` (in the
box's frame at the move's start) ends at ``X_C0C(q_start) Translation(dx, dy, 0) Rz(dyaw)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_teleop.world.world_config import MovingBoxConfig


def path_keyframes(mb: MovingBoxConfig) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """``(t_start, duration, q_start, q_end)`` of every move, ``q = (x, y, yaw)``."""
    q = np.zeros(3)
    out = []
    for m in mb.moves:
        c, s = math.cos(q[2]), math.sin(q[2])
        d = np.array([c * m.xyz[0] - s * m.xyz[1], s * m.xyz[0] + c * m.xyz[1]])
        q_end = np.array([q[0] + d[0], q[1] + d[1], q[2] + math.radians(m.yaw_deg)])
        out.append((m.time_s, m.duration_s, q.copy(), q_end))
        q = q_end
    return out


def path_state(mb: MovingBoxConfig, t: float) -> np.ndarray:
    """``[q (3), v (3)]`` of the box's joints at ``t`` (minimum-jerk moves)."""
    q = np.zeros(3)
    for t0, T, qa, qb in path_keyframes(mb):
        if t < t0:
            return np.concatenate([qa, np.zeros(3)])
        u = (t - t0) / T
        if u < 1.0:
            s = u**3 * (10 - 15 * u + 6 * u * u)
            ds = 30 * u * u * (1 - u) ** 2 / T
            return np.concatenate([qa + s * (qb - qa), ds * (qb - qa)])
        q = qb
    return np.concatenate([q, np.zeros(3)])


def box_transform(mb: MovingBoxConfig, t: float) -> RigidTransform:
    """``X_WC``: the box's pose at ``t`` on its path."""
    q = path_state(mb, t)[:3]
    X_C0C = RigidTransform(RotationMatrix.MakeZRotation(q[2]), [q[0], q[1], 0.0])
    return mb.box.pose.transform().multiply(X_C0C)


class BoxPathSource(LeafSystem):
    """The desired state of a moving box's joints.

    .. pydrake_system::

        name: BoxPathSource
        output_ports:
        - desired_state

    Ports:
        desired_state (6): ``[x, y, yaw, vx, vy, yaw rate]`` on the path at the context's
            time (:func:`path_state`); it has no state.
    """

    def __init__(self, mb: MovingBoxConfig):
        super().__init__()
        self._mb = mb
        self.DeclareVectorOutputPort(
            "desired_state",
            BasicVector(6),
            lambda c, o: o.SetFromVector(path_state(self._mb, c.get_time())),
            prerequisites_of_calc={self.time_ticket()},
        )


@dataclass
class MovingBoxHandles:
    """What :func:`add_moving_box` made: the model instance, the box body, its collision
    geometry and the pose at t = 0."""

    instance: object
    body: object
    geometry_id: object
    X_WC0: RigidTransform


def add_moving_box(plant, mb: MovingBoxConfig, name: str) -> MovingBoxHandles:
    """Adds the box, its three servoed joints and their actuators to an unfinalised plant."""
    instance = plant.AddModelInstance(name)
    X_WC0 = mb.box.pose.transform()
    light = SpatialInertia(0.1, np.zeros(3), UnitInertia.SolidSphere(0.01))
    bx = plant.AddRigidBody(f"{name}_x", instance, light)
    by = plant.AddRigidBody(f"{name}_y", instance, light)
    size = np.asarray(mb.box.size, dtype=float)
    body = plant.AddRigidBody(
        name, instance, SpatialInertia(mb.mass_kg, np.zeros(3), UnitInertia.SolidBox(*size))
    )
    C0 = plant.AddFrame(FixedOffsetFrame(f"{name}_C0", plant.world_frame(), X_WC0))
    joints = [
        plant.AddJoint(PrismaticJoint(f"{name}_jx", C0, bx.body_frame(), [1.0, 0.0, 0.0])),
        plant.AddJoint(
            PrismaticJoint(f"{name}_jy", bx.body_frame(), by.body_frame(), [0.0, 1.0, 0.0])
        ),
        plant.AddJoint(
            RevoluteJoint(f"{name}_jyaw", by.body_frame(), body.body_frame(), [0.0, 0.0, 1.0])
        ),
    ]
    for j in joints:
        actuator = plant.AddJointActuator(f"{j.name()}_servo", j)
        actuator.set_controller_gains(PdControllerGains(p=mb.kp, d=mb.kd))
    shape = Box(*size)
    gid = plant.RegisterCollisionGeometry(
        body, RigidTransform(), shape, name, CoulombFriction(0.8, 0.6)
    )
    plant.RegisterVisualGeometry(body, RigidTransform(), shape, name, [0.45, 0.45, 0.6, 1.0])
    return MovingBoxHandles(instance, body, gid, X_WC0)
