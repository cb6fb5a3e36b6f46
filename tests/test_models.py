"""Tests of our Panda and valve models (common.models, world.valve_model, world.valve_friction)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    AddMultibodyPlantSceneGraph,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    BodyIndex,
    FixedOffsetFrame,
    PdControllerGains,
    RevoluteJoint,
    SpatialInertia,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from scipy.optimize import brentq

from drake_teleop.common import models
from drake_teleop.common.models import add_model_package
from drake_teleop.robots.panda import (
    PANDA_ARM_URL,
    PANDA_FINGER_MAX,
    PANDA_Q_HOME,
    PANDA_Q_MAX,
    PANDA_Q_MIN,
    PANDA_TAU_MAX,
    PANDA_V_MAX,
    X_HAND_TCP,
    add_panda,
)
from drake_teleop.robots.robot_functions import PANDA_HAND_URL
from drake_teleop.world.valve_friction import (
    ValveFriction,
    add_valve_friction,
)
from drake_teleop.world.valve_model import (
    VALVE_SDF_URL,
    ValveParams,
    add_valve,
    make_valve_sdf,
    valve_grasp_pose,
    valve_pregrasp_pose,
)

# Franka's modified Denavit-Hartenberg table (Craig convention), rows (a, d, alpha) for
# joints 1..7 and the flange; frame i = frame i-1 * RotX(alpha) TransX(a) RotZ(q) TransZ(d).
_DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
    (0.0, 0.107, 0.0),  # flange, no joint
]


def _dh_flange(q: np.ndarray) -> np.ndarray:
    """4x4 pose of the flange in the base frame, plain numpy, from the DH table."""
    T = np.eye(4)
    for i, (a, d, alpha) in enumerate(_DH):
        theta = q[i] if i < 7 else 0.0
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        A = np.array(
            [
                [ct, -st, 0.0, a],
                [st * ca, ct * ca, -sa, -d * sa],
                [st * sa, ct * sa, ca, d * ca],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        T = T @ A
    return T


def _panda_diagram(time_step=0.001, X_WB=None, q0=None):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    handles = add_panda(plant, X_WB=X_WB, q0=q0)
    plant.Finalize()
    return builder, plant, scene_graph, handles


CONFIGS = [
    PANDA_Q_HOME,
    np.array([0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0]),
    np.array([0.5, 0.3, -0.2, -1.8, 0.3, 2.0, 0.5]),
    np.array([-1.0, -0.2, 0.4, -2.4, -0.5, 2.6, -1.2]),
    np.array([2.0, 1.2, -2.5, -0.7, 2.2, 0.4, -2.6]),
]


def test_package_uris_resolve_locally():
    package_map = add_model_package(PackageMap.MakeEmpty())
    assert package_map.GetPath(models.PACKAGE_NAME) == str(models.models_dir())
    for url in (PANDA_ARM_URL, PANDA_HAND_URL):
        path = package_map.ResolveUrl(url)
        assert path.startswith(str(models.models_dir())) and path.endswith(".urdf")
    # Registering again is idempotent; a conflicting folder is refused.
    add_model_package(package_map)
    other = PackageMap.MakeEmpty()
    other.Add(models.PACKAGE_NAME, "/tmp")
    with pytest.raises(ValueError, match="already registered"):
        add_model_package(other)
    with pytest.raises(TypeError):
        add_model_package("models/")


def test_models_dir_missing_is_a_clear_error(monkeypatch, tmp_path):
    # A package folder without package.xml (a broken install) is named in the error.
    monkeypatch.setattr(models, "_package_root", lambda: tmp_path)
    with pytest.raises(FileNotFoundError, match="model folder not found"):
        models.models_dir()


def test_models_dir_is_the_installed_package_with_package_xml():
    import drake_teleop_models

    assert models.models_dir() == Path(drake_teleop_models.__file__).parent
    assert (models.models_dir() / "package.xml").read_text().count(models.PACKAGE_NAME) == 1


def test_models_parse_strictly_without_warnings(caplog):
    plant = MultibodyPlant(0.001)
    scene_graph = SceneGraph()  # must outlive the parser
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant, scene_graph)
    parser.SetStrictParsing()  # any parser warning becomes an exception
    add_model_package(parser)
    with caplog.at_level("WARNING", logger="drake"):
        parser.AddModels(url=PANDA_ARM_URL)
        parser.AddModels(url=PANDA_HAND_URL)
    assert not [r for r in caplog.records if r.levelname in ("WARNING", "ERROR")]


# Franka's published joint limits (FCI "Robot and interface specifications"), written here
# so that the model and our constants are held to an outside source, not to each other.
FRANKA_Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
FRANKA_Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
FRANKA_V_MAX = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]
FRANKA_TAU_MAX = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]


def test_panda_structure_actuators_limits():
    for ours, franka in (
        (PANDA_Q_MIN, FRANKA_Q_MIN),
        (PANDA_Q_MAX, FRANKA_Q_MAX),
        (PANDA_V_MAX, FRANKA_V_MAX),
        (PANDA_TAU_MAX, FRANKA_TAU_MAX),
    ):
        np.testing.assert_array_equal(ours, franka)
    _, plant, _, h = _panda_diagram()
    assert plant.num_actuated_dofs(h.arm) == 7
    assert plant.num_actuated_dofs(h.hand) == 2
    assert plant.get_actuation_input_port(h.arm).size() == 7
    assert plant.get_actuation_input_port(h.hand).size() == 2
    assert plant.num_positions() == 9
    for i, name in enumerate(h.arm_joint_names):
        joint = plant.GetJointByName(name, h.arm)
        np.testing.assert_allclose(joint.position_lower_limits(), [PANDA_Q_MIN[i]])
        np.testing.assert_allclose(joint.position_upper_limits(), [PANDA_Q_MAX[i]])
        np.testing.assert_allclose(joint.velocity_upper_limits(), [PANDA_V_MAX[i]])
        actuator = plant.GetJointActuatorByName(f"panda_motor{i + 1}", h.arm)
        assert actuator.joint().name() == name
        assert actuator.effort_limit() == pytest.approx(PANDA_TAU_MAX[i])
    for name in h.finger_joint_names:
        joint = plant.GetJointByName(name, h.hand)
        np.testing.assert_allclose(joint.position_lower_limits(), [0.0])
        np.testing.assert_allclose(joint.position_upper_limits(), [0.04])
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        if body.index() != plant.world_body().index():
            assert body.default_spatial_inertia().IsPhysicallyValid(), body.name()
    gaz_masses = [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522]
    for i, m in enumerate(gaz_masses, start=1):
        assert plant.GetBodyByName(f"panda_link{i}").default_mass() == pytest.approx(m)
    assert plant.GetBodyByName("panda_hand").default_mass() == pytest.approx(0.73)


@pytest.mark.parametrize("q", CONFIGS, ids=range(len(CONFIGS)))
def test_flange_and_tcp_match_dh_table(q):
    X_WB = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.4, -0.1, 0.75])
    _, plant, _, h = _panda_diagram(X_WB=X_WB)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, h.arm, q)
    X_BF = plant.CalcRelativeTransform(context, h.base_frame, h.flange_frame)
    np.testing.assert_allclose(X_BF.GetAsMatrix4(), _dh_flange(q), atol=1e-12)
    X_WF = plant.CalcRelativeTransform(context, plant.world_frame(), h.flange_frame)
    np.testing.assert_allclose(X_WF.GetAsMatrix4(), X_WB.GetAsMatrix4() @ _dh_flange(q), atol=1e-12)
    # TCP: hand turned -45 deg about the flange z axis, then 0.1034 m along it.
    c, s = np.cos(-np.pi / 4), np.sin(-np.pi / 4)
    T_FE = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0.1034], [0, 0, 0, 1.0]])
    X_BE = plant.CalcRelativeTransform(context, h.base_frame, h.end_effector_frame)
    np.testing.assert_allclose(X_BE.GetAsMatrix4(), _dh_flange(q) @ T_FE, atol=1e-12)


def test_home_pose_is_reasonable_and_has_no_self_contact():
    builder, plant, scene_graph, h = _panda_diagram()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    np.testing.assert_allclose(plant.GetPositions(plant_context, h.arm), PANDA_Q_HOME)
    np.testing.assert_allclose(plant.GetPositions(plant_context, h.hand), [PANDA_FINGER_MAX] * 2)
    X_WE = plant.CalcRelativeTransform(plant_context, plant.world_frame(), h.end_effector_frame)
    # Franka's ready pose: TCP ~0.31 m in front of the base, ~0.49 m up, pointing down.
    np.testing.assert_allclose(X_WE.translation(), [0.307, 0.0, 0.487], atol=2e-3)
    assert X_WE.rotation().matrix()[:, 2] @ [0, 0, -1] > 0.999
    for q in CONFIGS:
        plant.SetPositions(plant_context, h.arm, q)
        query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
        assert not query.HasCollisions(), q


@pytest.mark.parametrize("q", CONFIGS[:3], ids=range(3))
def test_mass_matrix_symmetric_positive_definite(q):
    _, plant, _, h = _panda_diagram()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, h.arm, q)
    M = plant.CalcMassMatrix(context)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 1e-6


def test_add_panda_rejects_bad_input():
    plant = MultibodyPlant(0.001)
    with pytest.raises(ValueError, match="7 .*or 9"):
        add_panda(plant, q0=np.zeros(6))
    with pytest.raises(ValueError, match="panda_joint4"):
        add_panda(plant, q0=np.zeros(7))  # joint 4 must be negative
    with pytest.raises(ValueError, match="non-finite"):
        add_panda(plant, q0=[np.nan] * 7)
    with pytest.raises(ValueError, match="finger"):
        add_panda(plant, q0=np.r_[PANDA_Q_HOME, 0.05, 0.0])
    plant.Finalize()
    with pytest.raises(ValueError, match="unfinalised"):
        add_panda(plant)


def test_two_pandas_in_one_plant_with_prefixes():
    plant = MultibodyPlant(0.001)
    a = add_panda(plant, name_prefix="local")
    b = add_panda(plant, name_prefix="remote", X_WB=RigidTransform([1.0, 0.0, 0.0]))
    plant.Finalize()
    assert plant.GetModelInstanceName(a.arm) == "local::panda"
    assert plant.GetModelInstanceName(b.hand) == "remote::panda_hand"
    context = plant.CreateDefaultContext()
    pa = plant.CalcRelativeTransform(context, plant.world_frame(), a.end_effector_frame)
    pb = plant.CalcRelativeTransform(context, plant.world_frame(), b.end_effector_frame)
    np.testing.assert_allclose(pb.translation() - pa.translation(), [1.0, 0.0, 0.0], atol=1e-12)


def test_gravity_compensated_arm_holds_still():
    q0 = np.array([0.3, -0.5, 0.2, -2.0, 0.1, 1.7, 0.6])
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(0.4), [0.1, 0.2, 0.7])
    builder, plant, _, h = _panda_diagram(time_step=0.001, X_WB=X_WB, q0=q0)
    # Gravity torques from a separate context at the initial state, applied open loop: any
    # modelling inconsistency (gravity vs. dynamics) would make the arm drift.
    gravity_context = plant.CreateDefaultContext()
    tau_g = plant.CalcGravityGeneralizedForces(gravity_context)
    assert np.abs(tau_g).max() > 1.0  # the test is meaningless without load
    for instance in (h.arm, h.hand):
        u = -plant.GetVelocitiesFromArray(instance, tau_g)
        source = builder.AddSystem(ConstantVectorSource(u))
        builder.Connect(source.get_output_port(), plant.get_actuation_input_port(instance))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    q = plant.GetPositions(plant_context, h.arm)
    v = plant.GetVelocities(plant_context, h.arm)
    assert np.abs(q - q0).max() < 1e-5
    assert np.abs(v).max() < 1e-4
    # And without compensation the same arm falls, so the check above has teeth.
    builder, plant, _, h = _panda_diagram(time_step=0.001, X_WB=X_WB, q0=q0)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.1)
    q = plant.GetPositions(plant.GetMyContextFromRoot(simulator.get_context()), h.arm)
    assert np.abs(q - q0).max() > 1e-2


# ---------------------------------------------------------------------------------------
# Valve
# ---------------------------------------------------------------------------------------


def test_valve_sdf_file_matches_generator_and_parses_strictly():
    text = (models.models_dir() / "valve" / "valve.sdf").read_text()
    assert text == make_valve_sdf(ValveParams())
    plant = MultibodyPlant(0.001)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant, scene_graph)
    parser.SetStrictParsing()
    add_model_package(parser)
    (instance,) = parser.AddModels(url=VALVE_SDF_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("valve_block", instance))
    plant.Finalize()
    assert plant.num_positions() == 1 and plant.num_actuated_dofs(instance) == 1
    handle = plant.GetBodyByName("valve_handle", instance)
    assert handle.default_spatial_inertia().IsPhysicallyValid()
    joint = plant.GetJointByName("valve_joint", instance)
    assert joint.default_damping() == pytest.approx(ValveParams().damping)
    # The axis is the block's outward normal: turning moves the bar's end about V's z.
    context = plant.CreateDefaultContext()
    joint.set_angle(context, np.pi / 2)
    X_VH = plant.CalcRelativeTransform(
        context, plant.GetFrameByName("valve_block", instance), handle.body_frame()
    )
    np.testing.assert_allclose(
        X_VH.rotation().matrix(), RotationMatrix.MakeZRotation(np.pi / 2).matrix(), atol=1e-12
    )
    np.testing.assert_allclose(X_VH.translation(), 0.0, atol=1e-12)


def test_valve_params_yaml_and_validation():
    params = yaml_load_typed(schema=ValveParams, data="friction_torque: 0.5\nhandle_length: 0.1")
    assert params.friction_torque == 0.5 and params.handle_length == 0.1
    assert params.damping == ValveParams().damping
    with pytest.raises(ValueError, match="handle_thickness"):
        make_valve_sdf(ValveParams(handle_thickness=0.09))
    with pytest.raises(ValueError, match="hub_radius"):
        ValveParams(hub_radius=0.02).validate()
    with pytest.raises(ValueError, match="damping"):
        ValveParams(damping=-1.0).validate()
    with pytest.raises(ValueError, match="finite"):
        ValveParams(friction_torque=float("nan")).validate()
    with pytest.raises(ValueError, match="too stiff"):
        ValveFriction(ValveParams(friction_speed=0.001), time_step=0.001)
    ValveFriction(ValveParams(friction_speed=0.001), time_step=0.0)  # continuous: no bound


def _valve_sim(applied_torque: float, *, friction: bool, params=None, T=1.0):
    params = ValveParams() if params is None else params
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    X_WV = RigidTransform(RollPitchYaw(0.3, -0.5, 0.2), [0.5, 0.1, 0.3])
    valve = add_valve(plant, name="valve0", X_WV=X_WV, params=params)
    plant.Finalize()
    source = builder.AddSystem(ConstantVectorSource([applied_torque]))
    if friction:
        adder = builder.AddSystem(Adder(2, 1))
        friction_system = builder.AddSystem(ValveFriction(params, time_step=plant.time_step()))
        builder.Connect(
            plant.get_state_output_port(valve.instance), friction_system.get_input_port()
        )
        builder.Connect(friction_system.GetOutputPort("actuation"), adder.get_input_port(0))
        builder.Connect(source.get_output_port(), adder.get_input_port(1))
        builder.Connect(adder.get_output_port(), plant.get_actuation_input_port(valve.instance))
    else:
        builder.Connect(source.get_output_port(), plant.get_actuation_input_port(valve.instance))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(T)
    context = simulator.get_context()
    angle, rate = plant.get_state_output_port(valve.instance).Eval(
        plant.GetMyContextFromRoot(context)
    )
    if friction:
        sensed = friction_system.GetOutputPort("angle").Eval(
            friction_system.GetMyContextFromRoot(context)
        )
        assert sensed[0] == angle
    return angle, rate


def test_valve_turns_under_torque_with_damping():
    params = ValveParams()
    tau, b, inertia, T = 0.2, params.damping, params.axis_inertia(), 1.0
    angle, rate = _valve_sim(tau, friction=False, T=T)
    # I theta'' = tau - b theta', from rest (gravity acts along the axis of a centred bar
    # only, so it exerts no torque).
    k = b / inertia
    expected_rate = tau / b * (1 - np.exp(-k * T))
    expected_angle = tau / b * (T - (1 - np.exp(-k * T)) / k)
    assert rate == pytest.approx(expected_rate, rel=0.02)
    assert angle == pytest.approx(expected_angle, rel=0.02)


@pytest.mark.parametrize("applied", [0.15, 0.6])
def test_valve_friction_resists(applied):
    params = ValveParams()
    tau_c, w_s, b = params.friction_torque, params.friction_speed, params.damping
    angle, rate = _valve_sim(applied, friction=True, T=2.0)
    # Steady rate where friction plus damping balance the applied torque.
    omega = brentq(lambda w: applied - tau_c * np.tanh(w / w_s) - b * w, 0.0, applied / b)
    assert rate == pytest.approx(omega, rel=0.03)
    free_angle, _ = _valve_sim(applied, friction=False, T=2.0)
    # Friction takes at least tau_c of the applied torque once the valve moves.
    assert 0 < angle < (1 - 0.9 * min(tau_c / applied, 1.0)) * free_angle
    if applied < tau_c:
        assert rate < 0.6 * w_s  # below the breakaway torque it only creeps


def test_add_valve_friction_wires_and_names():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    valve = add_valve(plant, name="valve3")
    plant.Finalize()
    friction = add_valve_friction(builder, plant, valve)
    assert friction.get_name() == "valve3_friction"
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    valve.joint.set_angular_rate(plant_context, 1.0)
    tau = friction.GetOutputPort("actuation").Eval(friction.GetMyContextFromRoot(context))
    # tau = -tau_c tanh(omega / omega_s) at omega = 1 rad/s.
    params = ValveParams()
    expected = -params.friction_torque * np.tanh(1.0 / params.friction_speed)
    assert tau[0] == pytest.approx(expected)


def test_grasp_pose_fits_hand_around_handle():
    """The Panda hand at the grasp pose: open, it clears the valve; closing, it pinches the bar."""
    params = ValveParams()
    X_WV = RigidTransform(RollPitchYaw(0.0, -np.pi / 2, 0.4), [0.6, 0.0, 0.4])
    angle = 0.7
    X_WE = valve_grasp_pose(X_WV, params, angle)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    parser = Parser(plant)
    add_model_package(parser)
    (hand,) = parser.AddModels(url=PANDA_HAND_URL)
    plant.WeldFrames(
        plant.world_frame(),
        plant.GetFrameByName("panda_hand", hand),
        X_WE.multiply(X_HAND_TCP.inverse()),
    )
    valve = add_valve(plant, name="valve", X_WV=X_WV, params=params)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    valve.joint.set_angle(plant_context, angle)
    X_WE_check = plant.CalcRelativeTransform(
        plant_context, plant.world_frame(), plant.GetFrameByName("panda_hand_tcp", hand)
    )
    np.testing.assert_allclose(X_WE_check.GetAsMatrix4(), X_WE.GetAsMatrix4(), atol=1e-12)
    query_port = scene_graph.get_query_output_port()
    sg_context = scene_graph.GetMyContextFromRoot(context)

    def contacts(q_finger):
        plant.SetPositions(plant_context, hand, [q_finger, q_finger])
        query = query_port.Eval(sg_context)
        inspector = query.inspector()
        return {
            tuple(sorted((inspector.GetName(p.id_A), inspector.GetName(p.id_B))))
            for p in query.ComputePointPairPenetration()
        }

    assert contacts(PANDA_FINGER_MAX) == set()
    half = 0.5 * params.handle_thickness
    assert contacts(half + 0.002) == set()
    assert contacts(half - 0.001) == {
        ("panda_hand::panda_leftfinger_pad", "valve::handle_collision"),
        ("panda_hand::panda_rightfinger_pad", "valve::handle_collision"),
    }
    # Pre-grasp: backed off along the valve axis by the stand-off.
    X_pre = valve_pregrasp_pose(X_WV, params, 0.1, angle)
    axis_W = X_WV.rotation().matrix()[:, 2]
    np.testing.assert_allclose(X_pre.translation() - X_WE.translation(), 0.1 * axis_W, atol=1e-12)
    with pytest.raises(ValueError, match="standoff"):
        valve_pregrasp_pose(X_WV, params, -0.1)


def _pinch_and_turn(
    finger_force: float, contact_model: str = "hydroelastic_with_fallback"
) -> tuple[float, float, np.ndarray]:
    """Panda hand on a coaxial test wrist at the grasp pose; squeeze, turn the wrist 90 deg.

    Returns the wrist angle, the valve angle and the finger positions at the end.
    """
    params = ValveParams()
    X_WV = RigidTransform(RollPitchYaw(0.0, -np.pi / 2, 0.4), [0.6, 0.0, 0.4])
    X_WH = valve_grasp_pose(X_WV, params).multiply(X_HAND_TCP.inverse())
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=0.001, contact_model=contact_model)
    plant, _ = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    add_model_package(parser)
    (hand,) = parser.AddModels(url=PANDA_HAND_URL)
    rig = plant.AddModelInstance("rig")
    wrist = plant.AddRigidBody(
        "wrist", rig, SpatialInertia.SolidCylinderWithMass(1.0, 0.04, 0.05, [0, 0, 1])
    )
    # The wrist turns about the tool z axis, which is the valve axis at the grasp.
    base = plant.AddFrame(FixedOffsetFrame("rig_base", plant.world_frame(), X_WH))
    wrist_joint = plant.AddJoint(RevoluteJoint("rig_joint", base, wrist.body_frame(), [0, 0, 1]))
    plant.AddJointActuator("rig_motor", wrist_joint).set_controller_gains(
        PdControllerGains(p=100.0, d=5.0)
    )
    plant.WeldFrames(wrist.body_frame(), plant.GetFrameByName("panda_hand", hand))
    valve = add_valve(plant, name="valve", X_WV=X_WV, params=params)
    plant.Finalize()
    add_valve_friction(builder, plant, valve)
    turn = PiecewisePolynomial.CubicShapePreserving(
        [0.0, 0.3, 1.3, 1.8], np.array([[0.0, 0.0, np.pi / 2, np.pi / 2]]), True
    )
    wrist_reference = builder.AddSystem(TrajectorySource(turn, output_derivative_order=1))
    builder.Connect(wrist_reference.get_output_port(), plant.get_desired_state_input_port(rig))
    for instance, u in ((hand, [-finger_force] * 2), (rig, [0.0])):
        source = builder.AddSystem(ConstantVectorSource(u))
        builder.Connect(source.get_output_port(), plant.get_actuation_input_port(instance))
    simulator = Simulator(builder.Build())
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(plant_context, hand, [0.02, 0.02])
    simulator.AdvanceTo(1.8)
    return (
        wrist_joint.get_angle(plant_context),
        valve.joint.get_angle(plant_context),
        plant.GetPositions(plant_context, hand),
    )


@pytest.mark.parametrize(
    "contact_model",
    # Hydroelastic contact is the slower of the two to simulate.
    [pytest.param("hydroelastic_with_fallback", marks=pytest.mark.slow), "point"],
)
def test_hand_pinches_and_turns_the_valve_by_contact(contact_model):
    wrist, valve, fingers = _pinch_and_turn(20.0, contact_model)
    # The tool z axis is opposite to the valve axis, so the angles have opposite signs.
    assert wrist == pytest.approx(np.pi / 2, abs=0.01)
    assert -valve > np.deg2rad(85.0)
    assert abs(wrist + valve) < np.deg2rad(2.0)  # little slip in the grasp
    half = 0.5 * ValveParams().handle_thickness
    np.testing.assert_allclose(fingers, half, atol=5e-4)  # pads on the bar, barely sunk in
    # Fingers held open instead: they only push the bar once they sweep onto its sides, so
    # the valve lags far behind the wrist.
    wrist, valve, fingers = _pinch_and_turn(-20.0, contact_model)
    assert wrist == pytest.approx(np.pi / 2, abs=0.01)
    assert wrist + valve > np.deg2rad(30.0)
    np.testing.assert_allclose(fingers, PANDA_FINGER_MAX, atol=1e-4)


def test_one_friction_system_serves_several_valves_with_their_own_params():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    params = [ValveParams(friction_torque=0.2), ValveParams(friction_torque=0.5, viscous=0.05)]
    valves = [
        add_valve(plant, name=f"v{i}", X_WV=RigidTransform([0.3 * i, 0.0, 0.0]), params=p)
        for i, p in enumerate(params)
    ]
    plant.Finalize()
    plant.set_name("world")
    friction = add_valve_friction(builder, plant, valves)
    assert friction.get_name() == "world_valve_friction" and friction.num_valves == 2
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    rates, angles = (0.3, -2.0), (0.1, -0.4)
    for v, w, a in zip(valves, rates, angles, strict=True):
        v.joint.set_angular_rate(plant_context, w)
        v.joint.set_angle(plant_context, a)
    f_ctx = friction.GetMyContextFromRoot(context)
    tau = friction.GetOutputPort("actuation").Eval(f_ctx)
    for i, (p, w) in enumerate(zip(params, rates, strict=True)):
        expected = -p.friction_torque * np.tanh(w / p.friction_speed) - p.viscous * w
        assert tau[i] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(friction.GetOutputPort("angle").Eval(f_ctx), angles)
    # Each torque reaches its own valve's actuation input (through the demultiplexer).
    for i, v in enumerate(valves):
        port = plant.get_actuation_input_port(v.instance)
        assert port.Eval(plant_context)[0] == pytest.approx(tau[i], rel=1e-12)
    with pytest.raises(ValueError, match="at least one valve"):
        ValveFriction([])
