"""The valve: its parameters, its generated SDFormat, :func:`add_valve` and the grasp poses.

``models/valve/valve.sdf`` in our Drake package (:mod:`drake_teleop.common.models`) is
:func:`make_valve_sdf` of the default :class:`ValveParams`.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex

from drake_teleop.common.models import PACKAGE_NAME
from drake_teleop.robots.panda import PANDA_FINGER_MAX

VALVE_SDF_URL = f"package://{PACKAGE_NAME}/valve/valve.sdf"


@dataclass
class ValveParams:
    """Size, dynamics and friction of a valve; plain floats, loadable with ``yaml_load_typed``.

    Geometry in the valve frame V (origin on the block's front face, z the valve axis
    pointing out of the block, x along the handle bar at angle 0): the block fills
    ``z in [-block_depth, 0]``, the hub (a cylinder on the axis) ``z in [0, hub_length]``,
    the bar ``z in [hub_length, hub_length + handle_depth]``, ``handle_length`` along x and
    ``handle_thickness`` along y (what the fingers pinch; it must fit the 0-80 mm opening).

    Attributes:
        block_width: block size along V's x and y (m).
        block_depth: block size along V's z, behind the face (m).
        hub_radius: hub cylinder radius (m), below half the bar thickness so the fingers
            never touch it.
        hub_length: hub length: the bar's stand-off from the block face (m).
        handle_length: bar length along x (m).
        handle_thickness: bar size along y, across the fingers (m).
        handle_depth: bar size along the axis (m).
        handle_mass: mass of hub and bar (kg).
        rotor_inertia: extra rotational inertia about the axis (kg m^2): the stem and gear
            hidden in the block. It also keeps the explicit friction law below stable.
        damping: viscous joint damping (N m s/rad), in the joint (implicit in Drake's
            discrete solver).
        friction_torque: Coulomb friction torque tau_c (N m) of :class:`ValveFriction`.
        friction_speed: smoothing speed omega_s (rad/s) of the Coulomb law
            ``-tau_c * tanh(omega / omega_s)``.
        viscous: extra viscous friction (N m s/rad) applied by :class:`ValveFriction`.
        handle_mu: friction coefficient of the bar (the finger pads have 1.0).
        effort_limit: the valve actuator's effort limit (N m); must exceed the friction.
    """

    block_width: float = 0.08
    block_depth: float = 0.02
    hub_radius: float = 0.008
    hub_length: float = 0.04
    handle_length: float = 0.12
    handle_thickness: float = 0.025
    handle_depth: float = 0.02
    handle_mass: float = 0.2
    rotor_inertia: float = 0.01
    damping: float = 0.05
    friction_torque: float = 0.3
    friction_speed: float = 0.1
    viscous: float = 0.0
    handle_mu: float = 1.0
    effort_limit: float = 100.0

    @property
    def handle_height(self) -> float:
        """Distance from the block face to the bar's centre along the axis (m)."""
        return self.hub_length + 0.5 * self.handle_depth

    def axis_inertia(self) -> float:
        """Rotational inertia of the moving part about the valve axis (kg m^2)."""
        m, L, t = self.handle_mass, self.handle_length, self.handle_thickness
        return m * (L * L + t * t) / 12.0 + self.rotor_inertia

    def validate(self) -> None:
        """Raises ValueError naming the first bad parameter."""
        for name, value in dataclasses.asdict(self).items():
            if not np.isfinite(value):
                raise ValueError(f"ValveParams.{name} must be finite, got {value}")
        for name in (
            "block_width",
            "block_depth",
            "hub_radius",
            "hub_length",
            "handle_length",
            "handle_thickness",
            "handle_depth",
            "handle_mass",
            "friction_speed",
            "effort_limit",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"ValveParams.{name} must be > 0, got {getattr(self, name)}")
        for name in ("rotor_inertia", "damping", "friction_torque", "viscous", "handle_mu"):
            if getattr(self, name) < 0:
                raise ValueError(f"ValveParams.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.005 <= self.handle_thickness <= 2 * PANDA_FINGER_MAX - 0.01:
            raise ValueError(
                f"ValveParams.handle_thickness = {self.handle_thickness} m does not fit the "
                f"Panda's 0-{2 * PANDA_FINGER_MAX} m finger opening with 5 mm clearance a side"
            )
        if self.hub_radius >= 0.5 * self.handle_thickness:
            raise ValueError(
                f"ValveParams.hub_radius = {self.hub_radius} m must be below half the handle "
                f"thickness ({0.5 * self.handle_thickness} m) so the fingers clear the hub"
            )
        if self.handle_length <= 2 * self.hub_radius:
            raise ValueError("ValveParams.handle_length must exceed the hub diameter")
        if self.effort_limit <= self.friction_torque:
            raise ValueError(
                f"ValveParams.effort_limit = {self.effort_limit} N m must exceed "
                f"friction_torque = {self.friction_torque} N m"
            )


def _f(x: float) -> str:
    return f"{x:.9g}"


def make_valve_sdf(params: ValveParams | None = None, *, name: str = "valve") -> str:
    """SDFormat text of a valve model with ``params`` (``models/valve/valve.sdf`` = defaults).

    Links: ``valve_block`` (its frame is V, see :class:`ValveParams`; weld it) and
    ``valve_handle`` (hub and bar; its frame is V turned by the joint angle). Joint
    ``valve_joint``: revolute about V's z, unlimited, with damping and an actuator (the
    friction torque of :class:`ValveFriction` enters there).

    Args:
        params: the valve's parameters (validated); default :class:`ValveParams`.
        name: the SDF model name (the model instance name when parsed).
    """
    p = ValveParams() if params is None else params
    p.validate()
    if not name or any(c in name for c in "<>&\"' "):
        raise ValueError(f"valve model name must be a plain identifier, got {name!r}")
    m, L, t, h = p.handle_mass, p.handle_length, p.handle_thickness, p.handle_depth
    # The handle's inertia: the bar as a box about its centre, plus the rotor as a thin
    # disc on the axis (Ixx = Iyy = I/2), which keeps the tensor physically valid.
    ixx = m * (t * t + h * h) / 12.0 + 0.5 * p.rotor_inertia
    iyy = m * (L * L + h * h) / 12.0 + 0.5 * p.rotor_inertia
    izz = m * (L * L + t * t) / 12.0 + p.rotor_inertia
    bw, bd = p.block_width, p.block_depth
    z_bar = p.handle_height
    return f"""<?xml version="1.0"?>
<!-- A valve for drake_teleop: generated by drake_teleop.world.valve_model.make_valve_sdf. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{name}">
    <link name="valve_block">
      <inertial>
        <pose>0 0 {_f(-bd / 2)} 0 0 0</pose>
        <mass>1.0</mass>
        <inertia>
          <ixx>0.001</ixx><iyy>0.001</iyy><izz>0.001</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>
        </inertia>
      </inertial>
      <visual name="block_visual">
        <pose>0 0 {_f(-bd / 2)} 0 0 0</pose>
        <geometry><box><size>{_f(bw)} {_f(bw)} {_f(bd)}</size></box></geometry>
        <material><diffuse>0.45 0.47 0.5 1</diffuse></material>
      </visual>
      <collision name="block_collision">
        <pose>0 0 {_f(-bd / 2)} 0 0 0</pose>
        <geometry><box><size>{_f(bw)} {_f(bw)} {_f(bd)}</size></box></geometry>
      </collision>
    </link>
    <link name="valve_handle">
      <inertial>
        <pose>0 0 {_f(z_bar)} 0 0 0</pose>
        <mass>{_f(m)}</mass>
        <inertia>
          <ixx>{_f(ixx)}</ixx><iyy>{_f(iyy)}</iyy><izz>{_f(izz)}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>
        </inertia>
      </inertial>
      <visual name="hub_visual">
        <pose>0 0 {_f(p.hub_length / 2)} 0 0 0</pose>
        <geometry><cylinder><radius>{_f(p.hub_radius)}</radius>
          <length>{_f(p.hub_length)}</length></cylinder></geometry>
        <material><diffuse>0.3 0.3 0.3 1</diffuse></material>
      </visual>
      <collision name="hub_collision">
        <pose>0 0 {_f(p.hub_length / 2)} 0 0 0</pose>
        <geometry><cylinder><radius>{_f(p.hub_radius)}</radius>
          <length>{_f(p.hub_length)}</length></cylinder></geometry>
      </collision>
      <visual name="handle_visual">
        <pose>0 0 {_f(z_bar)} 0 0 0</pose>
        <geometry><box><size>{_f(L)} {_f(t)} {_f(h)}</size></box></geometry>
        <material><diffuse>0.85 0.15 0.1 1</diffuse></material>
      </visual>
      <collision name="handle_collision">
        <pose>0 0 {_f(z_bar)} 0 0 0</pose>
        <geometry><box><size>{_f(L)} {_f(t)} {_f(h)}</size></box></geometry>
        <drake:proximity_properties>
          <drake:rigid_hydroelastic/>
          <drake:mu_dynamic>{_f(p.handle_mu)}</drake:mu_dynamic>
          <drake:mu_static>{_f(p.handle_mu)}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
    <joint name="valve_joint" type="revolute">
      <parent>valve_block</parent>
      <child>valve_handle</child>
      <axis>
        <xyz>0 0 1</xyz>
        <limit><effort>{_f(p.effort_limit)}</effort></limit>
        <dynamics><damping>{_f(p.damping)}</damping></dynamics>
      </axis>
    </joint>
  </model>
</sdf>
"""


@dataclass(frozen=True)
class ValveHandles:
    """What :func:`add_valve` added to a plant.

    Attributes:
        instance: the valve's model instance (1 position, 1 velocity, 1 actuator). Its
            state output port ``plant.get_state_output_port(instance)`` is
            ``[angle, angular rate]``, the observable valve angle.
        joint: ``valve_joint``, revolute about V's z.
        valve_frame: V, the frame of ``valve_block`` (welded at ``X_WV``).
        handle_frame: the frame of ``valve_handle`` (V turned by the angle).
        X_WV: where the valve frame was welded.
        params: the parameters it was built with.
    """

    instance: ModelInstanceIndex
    joint: object
    valve_frame: Frame
    handle_frame: Frame
    X_WV: RigidTransform
    params: ValveParams


def add_valve(
    plant: MultibodyPlant,
    parser: Parser | None = None,
    *,
    name: str = "valve",
    X_WV: RigidTransform | None = None,
    params: ValveParams | None = None,
    parent_frame: Frame | None = None,
) -> ValveHandles:
    """Adds a valve (generated from ``params``) to ``plant``, its block welded at ``X_WV``.

    Args:
        plant: an unfinalised plant.
        parser: the parser to use (its model-name prefix applies); default a new one.
        name: model instance name, unique in the plant (e.g. ``"valve0"``).
        X_WV: pose of the valve frame V in the world (default identity).
        params: :class:`ValveParams` (default values if None).
        parent_frame: weld the valve's block to this frame instead of the world's (e.g. a
            moving box's body frame); ``X_WV`` is then its pose relative to that frame.

    Returns:
        :class:`ValveHandles`.
    """
    if plant.is_finalized():
        raise ValueError("add_valve needs an unfinalised MultibodyPlant")
    params = ValveParams() if params is None else params
    X_WV = RigidTransform() if X_WV is None else RigidTransform(X_WV)
    parser = Parser(plant) if parser is None else parser
    (instance,) = parser.AddModelsFromString(make_valve_sdf(params, name=name), "sdf")
    valve_frame = plant.GetFrameByName("valve_block", instance)
    parent = plant.world_frame() if parent_frame is None else parent_frame
    plant.WeldFrames(parent, valve_frame, X_WV)
    return ValveHandles(
        instance=instance,
        joint=plant.GetJointByName("valve_joint", instance),
        valve_frame=valve_frame,
        handle_frame=plant.GetFrameByName("valve_handle", instance),
        X_WV=X_WV,
        params=params,
    )


def valve_grasp_pose(
    X_WV: RigidTransform, params: ValveParams | None = None, angle: float = 0.0
) -> RigidTransform:
    """End-effector (``panda_hand_tcp``) pose X_WE that pinches the handle at ``angle``.

    The TCP sits on the valve axis at the bar's centre; the tool z axis points into the
    valve (E's z = -V's z, the approach direction) and the fingers close along the bar's
    thickness (E's y = the handle's y), so ``R_VE = Rz(angle) * Ry(pi)``.
    """
    params = ValveParams() if params is None else params
    R_VE = RotationMatrix.MakeZRotation(angle).multiply(RotationMatrix.MakeYRotation(np.pi))
    return RigidTransform(X_WV).multiply(RigidTransform(R_VE, [0.0, 0.0, params.handle_height]))


def valve_pregrasp_pose(
    X_WV: RigidTransform,
    params: ValveParams | None = None,
    standoff: float = 0.1,
    angle: float = 0.0,
) -> RigidTransform:
    """The grasp pose backed off by ``standoff`` (m) along the valve axis, same orientation."""
    if not np.isfinite(standoff) or standoff < 0:
        raise ValueError(f"standoff must be a finite distance >= 0, got {standoff}")
    X_WE = valve_grasp_pose(X_WV, params, angle)
    return X_WE.multiply(RigidTransform([0.0, 0.0, -standoff]))
