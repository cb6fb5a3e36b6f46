"""Robots over LCM (Drake's Franka driver messages) through in-process LCM (memq://).

The test plays the driver itself where it must misbehave (stale, wrong joint count, far
start, NaN) and uses the fake driver where it must behave like a robot.
"""

import json
import re

import numpy as np
import pytest
from drake import lcmt_panda_command, lcmt_panda_status
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import PandaCommandReceiver, PandaControlMode
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmSubscriberSystem

from drake_teleop.cli.main import main
from drake_teleop.hardware.options import RobotInterfaces
from drake_teleop.mappings import DirectMapping
from drake_teleop.studies import hardware_compare
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.demo import demo_script
from drake_teleop.teleop.handles import RobotInterfaceError, logs_to_dict
from drake_teleop.world.world_config import ValveConfig

DT = 1e-3


def _status(q, utime_us, *, v=None, n=None):
    msg = lcmt_panda_status()
    q = np.asarray(q, dtype=float)
    n = q.size if n is None else n
    msg.utime = int(utime_us)
    msg.num_joints = n
    msg.joint_position = q.tolist()
    msg.joint_velocity = (np.zeros(n) if v is None else np.asarray(v)).tolist()
    for name in (
        "joint_position_desired",
        "joint_velocity_desired",
        "joint_acceleration_desired",
        "joint_torque",
        "joint_torque_desired",
        "joint_torque_external",
    ):
        setattr(msg, name, [0.0] * n)
    return msg


class _ScriptedDriver:
    """The test as the driver: the teleop diagram with the local side over LCM and no
    fake driver; we publish statuses by hand and record the commands that come back."""

    def __init__(self, **interface):
        self.config = BilateralTeleopConfig()
        self.config.local.interface.kind = "lcm"
        for k, v in interface.items():
            setattr(self.config.local.interface, k, v)
        self.lcm = DrakeLcm("memq://")
        self.handles = MakeBilateralTeleopDiagram(
            self.config,
            DirectMapping.identity(3),
            script=demo_script(self.config),
            lcm={"local": self.lcm},
        )
        self.commands = []  # (diagram time, raw bytes)
        self.sim = self.handles.create_simulator()
        self.lcm.Subscribe(
            "PANDA_COMMAND",
            lambda data: self.commands.append((self.sim.get_context().get_time(), data)),
        )
        self.q0 = np.array(self.config.local.initial_q())

    def step(self, msg=None):
        """Publishes ``msg`` (if any), advances one driver period; False once stopped."""
        if msg is not None:
            self.lcm.Publish("PANDA_STATUS", msg.encode())
        t = self.sim.get_context().get_time()
        self.sim.AdvanceTo(t + DT)
        self.lcm.HandleSubscriptions(0)
        return not self.handles.interface_faults(self.sim.get_context())

    @property
    def time(self):
        return self.sim.get_context().get_time()


DEMO_S = 2.5


def _demo(lcm_side=None):
    config = BilateralTeleopConfig()
    kwargs = {}
    if lcm_side is not None:
        getattr(config, lcm_side).interface.kind = "lcm"
        config.fake_drivers = [lcm_side]
        kwargs = {"lcm": {lcm_side: DrakeLcm("memq://")}}
    handles = MakeBilateralTeleopDiagram(
        config, DirectMapping.identity(3), script=demo_script(config), **kwargs
    )
    sim = handles.create_simulator()
    sim.AdvanceTo(DEMO_S)
    handles.check_interfaces(sim.get_context())
    return handles, sim, logs_to_dict(handles, sim.get_context())


@pytest.fixture(scope="module")
def simulated_demo():
    return _demo()[2]


@pytest.mark.parametrize("side", ["local", "remote"])
@pytest.mark.slow
def test_a_side_over_lcm_follows_the_simulated_run(side, simulated_demo):
    """The demo script with one Panda behind the fake driver (in-process LCM, 1 kHz
    status and torque commands) against the all-simulated run of the same script."""
    handles, sim, logs = _demo(side)
    for ee in ("local", "remote"):
        p_sim = simulated_demo[f"{ee}_ee_pose"][:, :3]
        p_lcm = logs[f"{ee}_ee_pose"][:, :3]
        assert p_sim.shape == p_lcm.shape
        rms = np.sqrt(np.mean(np.sum((p_sim - p_lcm) ** 2, axis=1)))
        assert rms < 5e-3, ee
    # The bound means something: the hand travelled much farther than 5 mm.
    path = simulated_demo["local_ee_pose"][:, :3]
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).sum() > 0.2
    # The 1 ms round trip leaves the loop stable: no joint near its torque limit (a
    # delayed joint damping once made the wrist ring at +-12 Nm with the TCP path intact).
    limits = np.array([87.0] * 4 + [12.0] * 3)
    assert (np.abs(logs[f"{side}_joint_torque"]).max(axis=0) < 0.5 * limits).all()
    # Every millisecond a status came in and a command went out, none rejected.
    counts = handles.interface_counts(sim.get_context())[side]
    assert counts["received"] >= DEMO_S / DT - 5
    assert counts["rejected_nan"] == 0
    fake = handles.systems[f"{side}_fake_driver_arm_driver"].counts(sim.get_context())
    assert fake["received"] >= DEMO_S / DT - 5
    assert fake["rejected"] == 0


def test_stale_status_stops_commands_within_the_timeout():
    drv = _ScriptedDriver(status_timeout=0.05)
    k = 0
    while drv.time < 0.1 - 1e-9:
        assert drv.step(_status(drv.q0, 1000 * (k + 1)))
        k += 1
    t_stop = drv.time
    n_before = len(drv.commands)
    assert n_before >= 95  # one command per period once the first status was accepted
    while drv.step() and drv.time < 0.3:
        pass
    with pytest.raises(RobotInterfaceError, match="no valid status for 50 ms") as e:
        drv.handles.check_interfaces(drv.sim.get_context())
    assert not e.value.at_start
    assert "\n" not in str(e.value)
    t_last = drv.commands[-1][0]
    # Commands went on while the last status was fresh, and stopped within the timeout.
    assert t_stop + 0.03 < t_last <= t_stop + 0.05 + 2 * DT
    # The simulation stopped there too (the monitor), not at 0.3 s.
    assert drv.time < t_stop + 0.05 + 3 * DT

    # What we sent is what Drake's own PandaCommandReceiver reads in torque mode.
    raw = drv.commands[-1][1]
    sent = lcmt_panda_command.decode(raw)
    assert sent.control_mode_expected == lcmt_panda_status.CONTROL_MODE_TORQUE
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    lcm_system = builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddSystem(
        LcmSubscriberSystem.Make(
            "PANDA_COMMAND", lcmt_panda_command, lcm_system, use_cpp_serializer=True
        )
    )
    receiver = builder.AddSystem(PandaCommandReceiver(7, PandaControlMode.kTorque))
    builder.Connect(sub.get_output_port(), receiver.get_message_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    receiver.get_position_measured_input_port().FixValue(
        receiver.GetMyMutableContextFromRoot(sim.get_mutable_context()), np.zeros(7)
    )
    lcm.Publish("PANDA_COMMAND", raw)
    sim.AdvanceTo(0.01)
    tau = receiver.get_commanded_torque_output_port().Eval(
        receiver.GetMyContextFromRoot(sim.get_context())
    )
    np.testing.assert_allclose(tau, sent.joint_torque)
    assert np.abs(tau).max() > 1.0  # gravity compensation at least: not an empty message


def test_wrong_joint_count_refuses_to_start():
    drv = _ScriptedDriver()
    for k in range(20):
        if not drv.step(_status(np.r_[drv.q0, 0.0], 1000 * (k + 1))):
            break
    with pytest.raises(RobotInterfaceError) as e:
        drv.handles.check_interfaces(drv.sim.get_context())
    message = str(e.value)
    assert e.value.at_start
    assert "reports 8 joints" in message and "has 7" in message and "\n" not in message
    assert drv.commands == []


def test_far_start_posture_refuses_to_start():
    drv = _ScriptedDriver(max_start_distance=0.05)
    q = drv.q0.copy()
    q[3] += 0.2
    for k in range(20):
        if not drv.step(_status(q, 1000 * (k + 1))):
            break
    with pytest.raises(RobotInterfaceError, match=r"0\.200 rad .* at joint 4") as e:
        drv.handles.check_interfaces(drv.sim.get_context())
    assert e.value.at_start and "\n" not in str(e.value)
    assert drv.commands == []
    # Within the allowed distance it starts.
    drv = _ScriptedDriver(max_start_distance=0.25)
    for k in range(5):
        assert drv.step(_status(q, 1000 * (k + 1)))
    assert len(drv.commands) >= 3


def test_no_status_at_all_refuses_to_start():
    drv = _ScriptedDriver(start_timeout=0.02)
    while drv.step() and drv.time < 0.1:
        pass
    with pytest.raises(RobotInterfaceError, match="no valid status within 0.02 s") as e:
        drv.handles.check_interfaces(drv.sim.get_context())
    assert e.value.at_start
    assert drv.commands == []


def test_nan_statuses_are_rejected_and_counted():
    drv = _ScriptedDriver()
    arm = drv.handles.lcm_arms["local"]
    n_nan = 0
    for k in range(60):
        v = np.zeros(7)
        if k % 4 == 3:
            v[2] = np.nan
            n_nan += 1
        assert drv.step(_status(drv.q0 + 1e-4 * k, 1000 * (k + 1), v=v))
    counts = arm.counts(drv.sim.get_context())
    assert counts["rejected_nan"] == n_nan == 15
    assert counts["received"] == 60
    x = arm.GetOutputPort("arm_state").Eval(arm.GetMyContextFromRoot(drv.sim.get_context()))
    assert np.isfinite(x).all()
    # The last message (k = 59) had a NaN: the controller sees the one before it.
    np.testing.assert_allclose(x[:7], drv.q0 + 1e-4 * 58)
    assert len(drv.commands) >= 55
    for _, raw in drv.commands:
        assert np.isfinite(lcmt_panda_command.decode(raw).joint_torque).all()


def test_config_refuses_two_robots_on_the_same_channels():
    config = BilateralTeleopConfig()
    config.local.interface.kind = config.remote.interface.kind = "lcm"
    with pytest.raises(ValueError, match="share the LCM URL"):
        config.validate()
    config.remote.interface.command_channel = "PANDA_COMMAND_2"
    config.remote.interface.status_channel = "PANDA_STATUS_2"
    config.remote.interface.hand_command_channel = "PANDA_HAND_COMMAND_2"
    config.remote.interface.hand_status_channel = "PANDA_HAND_STATUS_2"
    config.validate()
    config.local.interface.kind = "usb"
    with pytest.raises(ValueError, match="local.interface.kind"):
        config.validate()
    with pytest.raises(ValueError, match="--fake-driver needs"):
        RobotInterfaces(fake_driver=True).apply(BilateralTeleopConfig())


def test_config_names_a_bad_fake_driver_or_meshcat_period():
    """The fake drivers and the Meshcat period are part of the config, checked by
    ``validate`` before anything is built."""
    config = BilateralTeleopConfig()
    config.fake_drivers = ["remote"]
    with pytest.raises(ValueError, match=r"fake driver on remote needs remote.interface.kind"):
        config.validate()
    config.fake_drivers = ["left"]
    with pytest.raises(ValueError, match="fake_drivers: 'left' is not a side"):
        config.validate()
    config = BilateralTeleopConfig()
    config.remote.interface.kind = "lcm"
    config.remote.valves = [ValveConfig()]
    with pytest.raises(ValueError, match="remote has valves but talks to a real robot"):
        config.validate()
    config.fake_drivers = ["remote"]
    config.validate()
    config.fake_driver.expire_sec = 0.0
    with pytest.raises(ValueError, match="fake_driver.expire_sec must be > 0"):
        config.validate()
    config = BilateralTeleopConfig()
    config.meshcat_publish_period = float("nan")
    with pytest.raises(ValueError, match="meshcat_publish_period must be > 0 s"):
        config.validate()
    # Through yaml: the dumped config loads back with the same fake driver settings.
    config = BilateralTeleopConfig()
    config.remote.interface.kind = "lcm"
    config.fake_drivers = ["remote"]
    config.fake_driver.damping = [1.0] * 7
    config.meshcat_publish_period = 0.04
    back = yaml_load_typed(schema=BilateralTeleopConfig, data=yaml_dump_typed(config))
    assert back.fake_drivers == ["remote"] and back.fake_driver.damping == [1.0] * 7
    assert back.meshcat_publish_period == 0.04
    assert (
        yaml_load_typed(
            schema=BilateralTeleopConfig, data=yaml_dump_typed(BilateralTeleopConfig())
        ).meshcat_publish_period
        is None
    )


def test_bilateral_command_with_the_fake_driver(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["bilateral", "--duration", "0.3", "--no-plots", "--out", str(out)]
    assert main([*args, "--remote", "lcm", "--fake-driver"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interfaces"] == {"local": "sim", "remote": "lcm"}
    assert summary["lcm_status"]["remote"]["received"] >= 295
    assert summary["local_remote_distance_m"]["max"] < 0.02
    capsys.readouterr()
    assert main([*args, "--force", "--fake-driver"]) == 2
    assert "--fake-driver needs --local lcm" in capsys.readouterr().err
    assert main([*args, "--force", "--local", "lcm", "--fake-driver", "--lcm-url", "x"]) == 2
    err = capsys.readouterr().err
    assert "--lcm-url" in err and len(err.strip().splitlines()) == 1


def test_fake_driver_holds_the_arm_without_commands():
    """No command (or an expired one): gravity compensation and damping, as the driver."""
    from drake_teleop.teleop.sides import make_fake_driver_diagram

    config = BilateralTeleopConfig()
    diagram, arm, _lcm = make_fake_driver_diagram(config, "local", lcm_url="memq://")
    sim = Simulator(diagram)
    sim.AdvanceTo(0.5)
    plant = diagram.GetSubsystemByName("local_plant")
    ctx = plant.GetMyContextFromRoot(sim.get_context())
    q = plant.GetPositions(ctx)[:7]
    np.testing.assert_allclose(q, config.local.initial_q(), atol=2e-3)
    assert arm.counts(sim.get_context()) == {"received": 0, "rejected": 0}


def test_a_controller_behind_the_driver_clock_stops():
    """The driver's utime runs twice as fast as the diagram: a controller at half real
    time. Commands stop once it is max_lag behind the clock reference (the freshest status
    of the first status_timeout = 50 ms), not before."""
    drv = _ScriptedDriver(max_lag=0.05)
    k = 0
    while drv.step(_status(drv.q0, 2000 * (k + 1))) and k < 200:
        k += 1
    with pytest.raises(RobotInterfaceError, match="fell 5[0-2] ms behind the driver") as e:
        drv.handles.check_interfaces(drv.sim.get_context())
    assert not e.value.at_start
    assert 0.095 < drv.commands[-1][0] <= 0.103


def test_a_stale_first_status_is_not_taken_for_lag():
    """A queued backlog at the start: the first status is 0.5 s older than the next ones,
    which then keep pace. The clock reference moves to the freshest one: no fault."""
    drv = _ScriptedDriver(max_lag=0.05)
    assert drv.step(_status(drv.q0, 1000))
    for k in range(1, 150):
        assert drv.step(_status(drv.q0, 500_000 + 1000 * k)), drv.handles.interface_faults(
            drv.sim.get_context()
        )
    assert len(drv.commands) >= 145


def test_fake_panda_driver_command_runs(capsys):
    assert main(["fake-panda-driver", "--lcm-url", "memq://", "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "status on PANDA_STATUS every 1 ms" in out
    assert "simulated 0.05 s" in out and "commands received 0, rejected 0" in out


def test_operator_wrench_as_joint_torques_is_the_wrench_on_the_hand():
    """J^T w equals the generalized force Drake computes for the same spatial force
    applied at the end effector's origin (so pushing a real robot by command is pushing it)."""
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.tree import MultibodyForces

    from drake_teleop.hardware.lcm_side import make_model_plant
    from drake_teleop.hardware.operator_torques import WrenchToJointTorques

    side = BilateralTeleopConfig().local
    plant, robot = make_model_plant(side, 0.03)
    system = WrenchToJointTorques(plant, robot.arm, robot.end_effector_frame)
    ctx = system.CreateDefaultContext()
    rng = np.random.default_rng(3)
    q = np.asarray(side.initial_q()) + rng.uniform(-0.3, 0.3, 7)
    w = rng.normal(size=6) * [1, 1, 1, 10, 10, 10]
    system.GetInputPort("arm_state").FixValue(ctx, np.r_[q, np.zeros(7)])
    system.GetInputPort("wrench").FixValue(ctx, w)
    tau = system.GetOutputPort("torque").Eval(ctx)

    pctx = plant.CreateDefaultContext()
    plant.SetPositions(pctx, robot.arm, q)
    forces = MultibodyForces(plant)
    frame = robot.end_effector_frame
    p_BE = frame.GetFixedPoseInBodyFrame().translation()
    frame.body().AddInForce(pctx, p_BE, SpatialForce(w[:3], w[3:]), plant.world_frame(), forces)
    expected = plant.GetVelocitiesFromArray(robot.arm, plant.CalcGeneralizedForces(pctx, forces))
    np.testing.assert_allclose(tau, expected, atol=1e-10)
    assert np.abs(expected).max() > 1.0


def test_the_hardware_comparison_prints_how_far_the_lcm_side_strays(capsys):
    """The study's own report on a short run (the slow test above bounds the whole demo)."""
    assert hardware_compare.main(["--duration", "0.05", "--side", "local"]) == 0
    out = capsys.readouterr().out
    line = r"local over LCM: \w+ end effector vs all-simulated: RMS ([\d.]+) mm"
    rms = [float(m) for m in re.findall(line, out)]
    assert len(rms) == 2 and max(rms) < 5.0, out
    assert "all simulated:" in out and "local over LCM (fake driver):" in out
