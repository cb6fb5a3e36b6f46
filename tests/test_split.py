"""The bilateral diagram cut into its two sides, each simulated in its own process
(``--parallel-sides``): every log and metric the same floats as the whole diagram's, with
a lossy, delayed channel and without the link layer; the partition of the diagram; and
what a split run refuses, each with a one-line error."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, PassThrough

from drake_teleop.cli import main as cli
from drake_teleop.link.channel import CommunicationChannel
from drake_teleop.link.link_config import (
    ChannelConfig,
    SafetyConfig,
)
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.experiment_config import (
    LinkConfig,
    SceneChoiceConfig,
    ValveExperimentConfig,
    apply_options,
)
from drake_teleop.tasks.valve.run_options import RunConfig, choose_parallel_sides
from drake_teleop.tasks.valve.trial import run_trial
from drake_teleop.tasks.valve.trial_setup import make_config
from drake_teleop.teleop import split as teleop_split
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.split import (
    SplitError,
    partition,
)
from drake_teleop.teleop.split_run import (
    ParallelSides,
    RemoteSideError,
)

# Wall and CPU time differ from run to run; so does the time a mapping call takes.
TIMING = {"wall_time_s", "real_time_factor", "cpu_time_s", "cpu_real_time_factor"}


@pytest.fixture(scope="module")
def setups():
    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    out = {}
    for method in ("iterative", "direct"):
        out[method] = valve_fits.fit_mapping(method, valve_trials.perturb_scene(scene, trial))
    return scene, trial, out


def _both(setups, method, t_max, **link):
    scene, trial, fits = setups
    mapping, info = fits[method]
    runs = []
    for parallel in (False, True):
        config = ValveExperimentConfig(
            scene=SceneChoiceConfig(valves=1),
            run=RunConfig(parallel_sides=parallel),
            link=LinkConfig(**link),
        )
        runs.append(
            run_trial(scene, method, trial, config, mapping=mapping, fit_info=info, t_max=t_max)
        )
    return runs


def _assert_same(whole, split):
    (m0, _, logs0), (m1, _, logs1) = whole, split
    assert list(logs1) == list(logs0)
    for k in logs0:
        assert logs1[k].shape == logs0[k].shape, k
        assert np.array_equal(logs1[k], logs0[k], equal_nan=True), k
    for k in set(m0) - TIMING:
        if k == "mapping_eval_ms":
            continue
        assert m1[k] == m0[k] or (m1[k] != m1[k] and m0[k] != m0[k]), k


@pytest.mark.slow
def test_split_trial_is_the_whole_trial_through_a_lossy_delayed_channel(setups):
    # Contact included: both hands reach valve 0 at about 7.5 s. The channel delays by
    # 30 +- 5 ms and loses one packet in ten: the halves must deliver each packet at the
    # whole diagram's times.
    channel = ChannelConfig(delay_s=0.03, jitter_s=0.005, loss=0.1)
    whole, split = _both(setups, "iterative", t_max=9.0, channel=channel)
    _assert_same(whole, split)
    m = split[0]
    assert m["channels"]["reference"]["packets_lost"] > 50  # the channel did lose packets
    assert max(np.abs(split[2]["remote_valve0_state"][:, 1])) > 0.05  # valve 0 turned
    assert m["mapping_calls"] == whole[0]["mapping_calls"] > 1500
    # Each process waits only while the other works (the waits do not overlap).
    waits = m["parallel_sides"]
    assert 0 < waits["local_wait_s"] + waits["remote_wait_s"] < m["wall_time_s"]


@pytest.mark.slow
def test_split_trial_is_the_whole_trial_without_the_link_layer(setups):
    # Then the cut signals pass zero-order holds, not channels.
    whole, split = _both(setups, "direct", t_max=3.0, safety=SafetyConfig(enabled=False))
    _assert_same(whole, split)
    assert "channels" not in split[0]


def _diagram_builder(setups, **kw):
    """The trial's config and script, as ``run_trial`` makes them."""
    scene, trial, fits = setups
    sc = valve_trials.perturb_scene(scene, trial)
    mapping = fits["iterative"][0]
    config, X_WE0 = make_config(sc, "iterative", mapping, trial)
    goals = valve_script.task_script(
        valve_script.operator_targets("iterative", sc), sc, valves=[0], home_X_WE=X_WE0
    )
    return config, mapping, valve_script.to_waypoints(goals)


def test_partition_of_the_trial_diagram(setups, monkeypatch):
    config, mapping, script = _diagram_builder(setups)
    seen = {}

    def spy(builder, plants):  # what the builder's partition gave
        seen.update(partition(builder, plants))
        return dict(seen)

    monkeypatch.setattr(teleop_split, "partition", spy)
    half = MakeBilateralTeleopDiagram(config, mapping, script=script, half="local")
    # Each side's senders stay with it; each receiver (channel) goes with its consumer.
    expect = {
        "local_plant": "local",
        "operator": "local",
        "forward_mapping": "local",
        "remote_mapping_guard": "local",  # named for the side it feeds
        "reference_packer": "local",
        "remote_reference_pose_hold": "local",  # the sent reference, recorded
        "feedback_channel": "local",
        "local_feedback": "local",
        "remote_plant": "remote",
        "backward_mapping": "remote",
        "reference_channel": "remote",
        "gripper_channel": "remote",
        "remote_reference_safety": "remote",
        "remote_valve0_state_logger": "remote",
    }
    assert {k: seen[k] for k in expect} == expect
    # The local half: its cut outputs are the two packets it sends, its input the one.
    assert sorted(half.cuts.outputs.values()) == [
        "operator:gripper_width",
        "reference_packer:y0",
    ]
    assert list(half.cuts.inputs.values()) == ["feedback_packer:y0"]
    assert half.cuts.period == config.reference_period
    assert half.backward_mapping is None and set(half.plants) == {"local"}


def test_a_diagram_coupled_at_every_step_cannot_be_split():
    builder = DiagramBuilder()
    local = builder.AddSystem(ConstantVectorSource([1.0]))
    local.set_name("local_plant")
    remote = builder.AddSystem(PassThrough(1))
    remote.set_name("remote_plant")
    builder.Connect(local.get_output_port(), remote.get_input_port())  # no sampler between
    with pytest.raises(SplitError, match="coupled at every step"):
        partition(builder, {"local": local, "remote": remote})


def test_half_refuses_what_reads_both_sides(setups):
    config, mapping, script = _diagram_builder(setups)
    with pytest.raises(ValueError, match="operator other than the script"):
        MakeBilateralTeleopDiagram(config, mapping, half="local")
    with pytest.raises(ValueError, match="half must be one of"):
        MakeBilateralTeleopDiagram(config, mapping, script=script, half="middle")
    lcm = dataclasses.replace(config)
    lcm.remote = dataclasses.replace(config.remote)
    lcm.remote.interface = dataclasses.replace(config.remote.interface, kind="lcm")
    lcm.remote.valves = []
    with pytest.raises(ValueError, match="robot over LCM"):
        MakeBilateralTeleopDiagram(lcm, mapping, script=script, half="local")


def test_a_channel_lag_of_half_its_period_or_more_is_refused():
    with pytest.raises(ValueError, match=r"sample_lag must be in \[0, period / 2\)"):
        CommunicationChannel(1, 0.01, sample_lag=0.005)


def test_a_failing_remote_half_is_a_one_line_error(setups):
    config, mapping, script = _diagram_builder(setups)

    def build(half):
        if half == "remote":
            raise ValueError("no remote world\nhere")
        return MakeBilateralTeleopDiagram(config, mapping, script=script, half=half)

    with pytest.raises(RemoteSideError) as e:
        ParallelSides(build)
    assert str(e.value) == "remote side: ValueError: no remote world here"


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--meshcat"], "not with --meshcat"),
        (["--operator", "camera"], "needs simulated robots and the ideal operator"),
        (["--scene", "moving"], "blocks move"),
    ],
)
def test_bad_parallel_sides_runs_are_one_line_errors(argv, fragment, tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(["valve", "--parallel-sides", "--method", "iterative", *argv, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert fragment in err and len(err.splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(
    "kwargs, parallel, words",
    [
        ({}, True, "two processes, one per side (auto: 2.0 of 2 cores free)"),
        ({"load": 0.6}, False, "one process (auto: 1.4 of 2 cores free, load 0.60; two"),
        ({"cpus": 16, "load": 3.0}, True, "(auto: 13.0 of 16 cores free)"),
        ({"meshcat": True}, False, "one process (auto: --meshcat draws both sides"),
        ({"moving": True}, False, "one process (auto: the blocks move and the online re-fit"),
        ({"camera": True}, False, "one process (auto: the camera operator reads both sides"),
        ({"lcm": True}, False, "one process (auto: a robot over LCM)"),
        ({"record": True}, False, "one process (auto: the recorder reads both sides)"),
    ],
)
def test_auto_splits_a_run_only_when_it_can_and_two_cores_are_free(kwargs, parallel, words):
    machine = {"cpus": 2, "load": 0.0}
    got, layout = choose_parallel_sides(None, **{**machine, **kwargs})
    assert got is parallel and words in layout


def test_an_explicit_choice_is_taken_as_given():
    assert choose_parallel_sides(True, cpus=1, load=5.0) == (
        True,
        "two processes, one per side (run.parallel_sides: true)",
    )
    assert choose_parallel_sides(False, cpus=64, load=0.0)[0] is False


def test_the_option_words_set_the_config():
    def chosen(word):
        config = apply_options(ValveExperimentConfig(), {"parallel_sides": word})
        return config.run.parallel_sides

    assert (chosen("auto"), chosen("on"), chosen("off")) == (None, True, False)
    assert ValveExperimentConfig().run.parallel_sides is None  # auto by default
