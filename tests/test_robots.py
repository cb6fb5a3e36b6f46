"""Robots as configuration: the shipped configs, add_robot, limits from the model, FK,
inertias, reach, the IK start, YAML round trips and bad configs."""

import itertools
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from drake_teleop.common.models import models_dir
from drake_teleop.robots import (
    RobotConfig,
    RobotError,
    add_robot,
    arm_reach,
    end_effector_pose,
    load_robot,
    robot_names,
    solve_start_configuration,
)

URDF = {"panda": "panda/panda_arm.urdf", "arm6": "arm6/arm6.urdf"}
TOOL_DOWN = RotationMatrix.MakeYRotation(np.pi)


def _plant(config, **kw):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), builder)
    robot = add_robot(plant, config, **kw)
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, robot


def _urdf_limits(name):
    root = ET.parse(models_dir() / URDF[name]).getroot()
    out = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        if j.get("type") == "revolute" and lim is not None:
            out[j.get("name")] = [
                float(lim.get(k)) for k in ("lower", "upper", "velocity", "effort")
            ]
    return out


def test_shipped_robots_load_with_their_joint_counts():
    assert {"panda", "arm6"} <= set(robot_names())
    panda, arm6 = load_robot("panda"), load_robot("arm6")
    _, plant, _, p = _plant(panda)
    assert (p.num_joints, p.redundant, plant.num_actuated_dofs(p.arm)) == (7, True, 7)
    _, plant, _, a = _plant(arm6)
    assert (a.num_joints, a.redundant, plant.num_actuated_dofs(a.arm)) == (6, False, 6)
    # Both carry the Panda hand, a separate instance with its two fingers.
    assert plant.num_actuated_dofs(a.hand) == 2
    assert a.end_effector_frame.name() == "panda_hand_tcp"


@pytest.mark.parametrize("name", ["panda", "arm6"])
def test_limits_are_the_model_files(name):
    """Position, velocity and effort limits in the handles are the URDF's <limit> values
    (parsed here independently with ElementTree)."""
    _, _, _, robot = _plant(load_robot(name))
    urdf = _urdf_limits(name)
    expected = np.array([urdf[j] for j in robot.arm_joint_names])
    got = np.stack([robot.q_min, robot.q_max, robot.v_max, robot.tau_max], axis=1)
    np.testing.assert_array_equal(got, expected)


def _arm6_fk(q):
    """arm6's flange pose from its design lengths (numpy, independent of Drake)."""

    def Rz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])

    def Ry(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])

    steps = [(0.10, Rz), (0.30, Ry), (0.42, Ry), (0.20, Rz), (0.22, Ry), (0.06, Rz)]
    R, p = np.eye(3), np.zeros(3)
    for (d, rot), qi in zip(steps, q, strict=True):
        p = p + R @ [0, 0, d]
        R = R @ rot(qi)
    return R, p + R @ [0, 0, 0.02]


def test_arm6_forward_kinematics_matches_its_design():
    config = load_robot("arm6")
    diagram, plant, _, robot = _plant(config)
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(robot.q_min, robot.q_max)
        plant.SetPositions(ctx, robot.arm, q)
        X = robot.flange_frame.CalcPoseInWorld(ctx)
        R, p = _arm6_fk(q)
        np.testing.assert_allclose(X.translation(), p, atol=1e-12)
        np.testing.assert_allclose(X.rotation().matrix(), R, atol=1e-12)
    # At home the hand points straight down, 0.45 m in front of and above the base.
    X_WE = end_effector_pose(config)
    np.testing.assert_allclose(X_WE.translation(), [0.45, 0.0, 0.45], atol=2e-4)
    assert X_WE.rotation().matrix()[2, 2] < -0.9999


def test_arm6_inertias_are_solid_cylinders_of_its_link_shapes():
    """Each link's inertia is that of a solid cylinder of its mass and of the size of its
    `<link>_body` collision cylinder (computed here from the shape), and physically valid."""
    root = ET.parse(models_dir() / URDF["arm6"]).getroot()
    _, plant, _, robot = _plant(load_robot("arm6"))
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name")
        cyl = next(c for c in link.iter("collision") if c.get("name") == f"{name}_body")
        r = float(cyl.find("geometry/cylinder").get("radius"))
        L = float(cyl.find("geometry/cylinder").get("length"))
        body = plant.GetBodyByName(name, robot.arm)
        M = body.default_spatial_inertia()
        assert M.IsPhysicallyValid()
        m = body.default_mass()
        assert m > 0
        I = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(
            np.diag(I), [m * (3 * r * r + L * L) / 12] * 2 + [m * r * r / 2], rtol=1e-5
        )
        np.testing.assert_allclose(
            M.get_com(), [0, 0, float(cyl.find("origin").get("xyz").split()[2])]
        )
    total = sum(plant.get_body(i).default_mass() for i in plant.GetBodyIndices(robot.arm))
    assert 12.0 < total < 20.0  # a UR5-class arm (18 kg) of similar reach


@pytest.mark.parametrize("name", ["panda", "arm6"])
def test_every_body_has_a_physically_valid_inertia(name):
    _, plant, _, robot = _plant(load_robot(name))
    for inst in (robot.arm, robot.hand):
        for i in plant.GetBodyIndices(inst):
            body = plant.get_body(i)
            if body.default_mass() > 0:
                assert body.default_spatial_inertia().IsPhysicallyValid(), body.name()


def test_reach():
    """The Panda's estimated reach is Franka's 0.855 m to within 1 cm; arm6's is the sum of
    its link lengths (it can stretch straight), 0.92 m, found to within 5 mm."""
    panda, arm6 = arm_reach(load_robot("panda")), arm_reach(load_robot("arm6"))
    assert abs(panda - 0.855) < 0.01
    assert 0.915 < arm6 <= 0.92 + 1e-9


@pytest.mark.parametrize("name", ["panda", "arm6"])
def test_home_posture_is_free_of_self_contact(name):
    diagram, plant, sg, robot = _plant(load_robot(name))
    ctx = diagram.CreateDefaultContext()
    query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx))
    assert query.ComputePointPairPenetration() == []
    assert not query.HasCollisions()


def test_arm6_reaches_its_workspace_with_the_hand_down():
    """IK finds, at every point of a 3 x 3 x 3 grid of arm6's workspace box, a posture with
    the hand pointing straight down, inside the limits, at that pose, and away from
    singularities (smallest singular value of the 6 x 6 Jacobian > 0.05)."""
    config = load_robot("arm6")
    _, plant, _, robot = _plant(config)
    ctx = plant.CreateDefaultContext()
    W = plant.world_frame()
    b = config.workspace.bounds()
    for p in itertools.product(*[np.linspace(lo, hi, 3) for lo, hi in b]):
        X = RigidTransform(TOOL_DOWN, p)
        q = solve_start_configuration(config, X)
        assert np.all(q >= robot.q_min) and np.all(q <= robot.q_max)
        plant.SetPositions(ctx, robot.arm, q)
        X_got = robot.end_effector_frame.CalcPoseInWorld(ctx)
        np.testing.assert_allclose(X_got.translation(), p, atol=2e-5)
        assert X_got.rotation().matrix()[2, 2] < -0.9999
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, robot.end_effector_frame, np.zeros(3), W, W
        )[:, :6]
        assert np.linalg.svd(J, compute_uv=False)[-1] > 0.05, p


def test_ik_start_with_a_moved_base_and_an_unreachable_pose():
    config = load_robot("arm6")
    X_WB = RigidTransform(RollPitchYaw(0, 0, 0.7), [0.2, -0.3, 0.1])
    X_WE = X_WB.multiply(RigidTransform(RotationMatrix.MakeYRotation(2.8), [0.55, 0.1, 0.3]))
    q = solve_start_configuration(config, X_WE, X_WB=X_WB)
    X = end_effector_pose(config, X_WB=X_WB, q0=q)
    np.testing.assert_allclose(X.translation(), X_WE.translation(), atol=2e-5)
    angle = X.rotation().InvertAndCompose(X_WE.rotation()).ToAngleAxis().angle()
    assert angle < 2e-4
    with pytest.raises(RuntimeError, match="no arm6 configuration reaches"):
        solve_start_configuration(config, RigidTransform([1.5, 0.0, 0.4]), restarts=2)


def test_two_robots_of_different_kinds_in_one_plant():
    plant = MultibodyPlant(1e-3)
    a = add_robot(plant, load_robot("panda"), name_prefix="local")
    b = add_robot(plant, load_robot("arm6"), name_prefix="remote", X_WB=RigidTransform([0, 2, 0]))
    plant.Finalize()
    assert plant.GetModelInstanceName(a.arm) == "local::panda"
    assert plant.GetModelInstanceName(b.hand) == "remote::panda_hand"
    assert plant.num_actuated_dofs() == 7 + 2 + 6 + 2
    X = b.end_effector_frame.CalcPoseInWorld(plant.CreateDefaultContext())
    np.testing.assert_allclose(X.translation(), [0.45, 2.0, 0.45], atol=2e-4)


def test_no_gripper_and_an_end_effector_offset():
    config = load_robot("arm6")
    config.gripper = "none"
    config.end_effector_frame = "arm6_flange"
    config.end_effector_xyz = [0.0, 0.0, 0.15]
    plant = MultibodyPlant(0.0)
    robot = add_robot(plant, config, q0=np.zeros(6))
    plant.Finalize()
    assert robot.hand is None and robot.finger_joint_names == ()
    X = robot.end_effector_frame.CalcPoseInWorld(plant.CreateDefaultContext())
    np.testing.assert_allclose(X.translation(), [0, 0, 1.32 + 0.15], atol=1e-12)
    with pytest.raises(ValueError, match="q0 must have 6 \\(arm\\) entries"):
        add_robot(MultibodyPlant(0.0), config, q0=np.zeros(8))


def test_q0_with_fingers_and_out_of_limits():
    config = load_robot("arm6")
    plant = MultibodyPlant(0.0)
    robot = add_robot(plant, config, q0=[*config.q_home, 0.01, 0.02])
    np.testing.assert_array_equal(robot.finger_q0, [0.01, 0.02])
    np.testing.assert_array_equal(robot.finger_max, [0.04, 0.04])  # the hand's URDF
    with pytest.raises(ValueError, match="arm6_joint5's limits"):
        add_robot(MultibodyPlant(0.0), config, q0=[0, 0, 0, 0, 2.5, 0])


@pytest.mark.parametrize("name", ["panda", "arm6"])
def test_yaml_round_trip(tmp_path, name):
    config = load_robot(name)
    path = tmp_path / f"my_{name}.yaml"
    path.write_text(yaml_dump_typed(config))
    again = load_robot(path)
    assert again == config


def _bad(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(RobotError) as info:
        load_robot(path)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_bad_robot_configs_fail_with_one_line(tmp_path):
    with pytest.raises(RobotError, match=r"unknown robot 'ur5'.*shipped robots: \[.*'arm6'"):
        load_robot("ur5")
    with pytest.raises(RobotError, match="no robot file at"):
        load_robot(tmp_path / "missing.yaml")
    good = yaml_dump_typed(load_robot("arm6"))
    assert "bad.yaml is not a valid robot config" in _bad(tmp_path, good + "colour: blue\n")
    assert "q_home must be 6 finite values" in _bad(
        tmp_path, good.replace("q_home: [0.0, 0.1694", "q_home: [0.1694")
    )
    assert "arm6_joint3's limits" in _bad(tmp_path, good.replace("1.8458", "2.9"))
    assert "do not match the model's moving joints" in _bad(
        tmp_path, good.replace("arm6_joint6", "wrist_roll")
    )
    assert "gripper must be one of" in _bad(
        tmp_path, good.replace("gripper: panda_hand", "gripper: claw")
    )
    assert "model_url must be a package:// or file:// URL" in _bad(
        tmp_path, good.replace("package://drake_teleop_models/arm6/arm6.urdf", "arm6.urdf")
    )
    assert "cannot load" in _bad(tmp_path, good.replace("arm6/arm6.urdf", "arm6/arm7.urdf"))
    assert "flange_frame 'tool0' is not a frame" in _bad(
        tmp_path, good.replace("flange_frame: arm6_flange", "flange_frame: tool0")
    )
    config = load_robot("arm6")
    config.arm_joints = config.arm_joints[:5]
    config.q_home = config.q_home[:5]
    with pytest.raises(RobotError, match="at least 6 joints"):
        config.validate()
    config = RobotConfig(name="x", model_url="package://drake_teleop_models/arm6/arm6.urdf")
    with pytest.raises(RobotError, match="base_frame must name a frame"):
        config.validate()


# ----- the robots in the controllers, the diagram and the CLI ---------------------------


def test_six_joint_arm_has_no_nullspace_term_and_the_models_torque_limits():
    """On arm6 the controller's torque, off its nominal posture and with a pose error, is
    exactly gravity compensation + J^T f (no posture spring, though one is asked for),
    saturated at the effort limits of arm6.urdf."""
    from drake_teleop.control.impedance import (
        CartesianImpedanceController,
        ImpedanceGains,
    )

    plant = MultibodyPlant(1e-3)
    robot = add_robot(plant, load_robot("arm6"))
    plant.Finalize()
    E, W = robot.end_effector_frame, plant.world_frame()
    gains = ImpedanceGains(kp=300.0, kv=0.0, kpr=4.0, kvr=0.0)
    ctrl = CartesianImpedanceController(plant, robot.arm, E, gains, nullspace_stiffness=50.0)
    np.testing.assert_array_equal(ctrl.torque_limits, [150, 150, 150, 28, 28, 28])
    q = robot.q0 + np.array([0.2, -0.1, 0.2, 0.3, -0.2, 0.4])
    pctx = plant.CreateDefaultContext()
    plant.SetPositions(pctx, robot.arm, q)
    X = E.CalcPoseInWorld(pctx)
    p_d = X.translation() + [0.02, -0.01, 0.03]
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("arm_state").FixValue(ctx, np.r_[q, np.zeros(6)])
    ctrl.GetInputPort("desired_pose").FixValue(ctx, np.r_[p_d, X.rotation().ToQuaternion().wxyz()])
    ctrl.GetInputPort("desired_velocity").FixValue(ctx, np.zeros(6))
    J = plant.CalcJacobianSpatialVelocity(pctx, JacobianWrtVariable.kV, E, np.zeros(3), W, W)
    f = np.r_[0.0, 0.0, 0.0, gains.kp * (p_d - X.translation())]
    expected = -plant.CalcGravityGeneralizedForces(pctx)[:6] + J[:, :6].T @ f
    np.testing.assert_allclose(ctrl.GetOutputPort("actuation").Eval(ctx), expected, atol=1e-6)


def test_bilateral_diagram_with_different_robots_and_one_without_a_gripper():
    from drake_teleop.mappings import DirectMapping
    from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
    from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
    from drake_teleop.teleop.handles import logs_to_dict

    config = BilateralTeleopConfig()
    arm6 = load_robot("arm6")
    arm6.gripper = "none"
    arm6.end_effector_frame = "arm6_flange"
    config.remote.robot = arm6
    handles = MakeBilateralTeleopDiagram(config, DirectMapping.identity(3))
    assert set(handles.grippers) == {"local"}
    assert handles.controllers["remote"].GetOutputPort("actuation").size() == 6
    sim = handles.create_simulator()
    sim.AdvanceTo(0.1)
    logs = logs_to_dict(handles, sim.get_context())
    assert logs["remote_arm_state"].shape[1] == 12 and logs["local_arm_state"].shape[1] == 14
    assert "remote_gripper_width" not in logs and "local_gripper_width" in logs
    config.remote.q0 = [0.0] * 7
    with pytest.raises(ValueError, match=r"remote.q0 must be empty .* or 6 finite joint values"):
        MakeBilateralTeleopDiagram(config, DirectMapping.identity(3))


def test_robots_command_lists_the_shipped_robots(capsys):
    from drake_teleop.cli import main as cli

    assert cli.main(["robots"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[:3] for line in lines] == [
        ["arm6", "6", "joints"],
        ["panda", "7", "joints"],
    ]
    assert "reach 0.920 m" in lines[0] and "reach 0.858 m" in lines[1]


@pytest.mark.parametrize("command", ["valve", "bilateral"])
def test_unknown_robot_is_a_one_line_error(tmp_path, capsys, command):
    from drake_teleop.cli import main as cli

    out = tmp_path / "out"
    assert cli.main([command, "--remote-robot", "ur5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"drake-teleop {command}: error: ") and "unknown robot 'ur5'" in err
    assert "\n" not in err
    assert not out.exists()  # refused before anything was written


def test_bilateral_command_starts_a_different_remote_robot_at_the_mapped_pose(tmp_path):
    """With arm6 remote and the identity mapping, the remote hand starts where the local
    Panda's is (an IK start), not at arm6's own home 15 cm away."""
    import json

    from drake_teleop.cli import main as cli

    out = tmp_path / "bil"
    rc = cli.main(
        [
            "bilateral",
            "--duration",
            "0.3",
            "--remote-robot",
            "arm6",
            "--no-plots",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"] == {"local": "panda", "remote": "arm6"}
    assert summary["local_remote_distance_m"]["max"] < 0.01


def test_an_lcm_side_must_be_a_panda():
    """The LCM interface speaks Drake's Franka driver messages: another robot there is a
    config error, named before anything is built."""
    from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig

    config = BilateralTeleopConfig()
    config.remote.robot = load_robot("arm6")
    config.remote.interface.kind = "lcm"
    with pytest.raises(ValueError, match=r"remote.interface is lcm.*'arm6', not a Panda"):
        config.validate()
    config.remote.robot = load_robot("panda")
    config.validate()
