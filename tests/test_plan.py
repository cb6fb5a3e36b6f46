"""Plans with limits: the estimates commands check before any work, and what lifts them."""

import subprocess
import sys

import pytest

from drake_teleop.cli import main as cli
from drake_teleop.common.errors import InputError
from drake_teleop.common.plan import Plan, announce, check_plan, human_duration
from drake_teleop.sweep.sweep import expand
from drake_teleop.sweep.sweep_config import check_spec, planned_trials
from drake_teleop.tasks.valve import trials as valve_trials


def _plan(amount, wall_s=None):
    return Plan(
        what="--things 3",
        amount=amount,
        unit="things",
        limit=10,
        why="ten is plenty",
        wall_s=wall_s,
    )


def test_a_plan_at_its_limit_runs_one_past_it_is_refused_naming_the_override():
    check_plan(_plan(10))
    with pytest.raises(InputError) as e:
        check_plan(_plan(10.5))
    message = str(e.value)
    assert "\n" not in message
    assert message.startswith("--things 3 is about 10 things")  # 10.5 printed whole
    assert "past the limit of 10 things (ten is plenty); pass --no-limits" in message
    check_plan(_plan(1e30), no_limits=True)


def test_only_a_long_plan_is_announced(capsys):
    assert not announce(_plan(5))  # no estimate of its time
    assert not announce(_plan(5, wall_s=59.0))
    assert capsys.readouterr().out == ""
    assert announce(_plan(5, wall_s=3600.0 * 5))
    assert capsys.readouterr().out == "plan: --things 3, about 5 things (about 5.0 h)\n"


@pytest.mark.parametrize(
    "seconds, text",
    [
        (45, "45 s"),
        (600, "10 min"),
        (3 * 3600, "3.0 h"),
        (5 * 86400, "5.0 days"),
        (3.15576e9, "100 years"),
        (float("inf"), "forever"),
    ],
)
def test_human_duration(seconds, text):
    assert human_duration(seconds) == text


def test_trials_are_drawn_one_at_a_time_as_they_were_drawn_in_a_list():
    # The list the sampler returned before it drew lazily, written out: the same draws.
    import numpy as np

    rng = np.random.default_rng(7)
    expected = []
    for _ in range(6):
        expected.append(
            valve_trials.TrialParams(
                seed=int(rng.integers(2**31)),
                position_noise_m=0.004,
                angle_noise_deg=3.0,
                operator_stiffness_scale=float(rng.uniform(0.8, 1.25)),
                operator_speed_scale=float(rng.uniform(0.8, 1.2)),
                valve_friction_scale=float(rng.uniform(0.7, 1.3)),
            )
        )
    assert valve_trials.sample_trials(6, 7) == expected
    assert [valve_trials.trial_at(k, 7) for k in range(6)] == expected
    # The nominal trial draws nothing: the next ones are the first draws.
    nominal = valve_trials.sample_trials(3, 7, nominal_first=True)
    assert nominal[0] == valve_trials.TrialParams(seed=7) and nominal[1:] == expected[:2]


@pytest.mark.parametrize(
    "grid",
    [
        {},
        {"link.channel.delay_s": [0.0, 0.05, 0.1]},
        {"mu": [0.3, 0.4], "link.channel.delay_s": [0.0, 0.05]},  # mu: iterative only
    ],
)
def test_a_sweeps_planned_trials_are_the_tasks_it_expands_to(grid):
    raw = {
        "name": "s",
        "scene": ["default", "large"],
        "methods": ["direct", "iterative"],
        "trials": 3,
        "grid": grid,
    }
    spec = check_spec(raw)
    assert planned_trials(spec) == len(expand(spec))


def test_no_limits_lifts_the_limit_and_the_run_goes_on_to_its_next_check(tmp_path, capsys):
    (tmp_path / "a_file").write_text("keep")
    args = ["valve", "--method", "direct", "--trials", "30000", "--out", str(tmp_path / "a_file")]
    assert cli.main(args) == 2
    assert "past the limit" in capsys.readouterr().err
    assert cli.main([*args, "--no-limits"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("--out " + str(tmp_path / "a_file") + " exists and is not a folder")
    assert (tmp_path / "a_file").read_text() == "keep"


@pytest.mark.slow
def test_a_long_valve_run_prints_its_plan_before_its_first_trial(tmp_path):
    # Five one-valve trials: ~70 simulated s, announced before the first trial starts;
    # the run is stopped once its plan line is out.
    cmd = [
        sys.executable,
        "-m",
        "drake_teleop.cli",
        "valve",
        "--method",
        "direct",
        "--trials",
        "5",
        "--valves",
        "1",
        "--no-plots",
        "--out",
        str(tmp_path / "run"),
    ]
    lines = []
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) as proc:
        try:
            for line in proc.stdout:
                lines.append(line.rstrip("\n"))
                if line.startswith("plan: "):
                    break
        finally:
            proc.kill()
    assert lines[-1] == (
        "plan: --trials 5 x 1 method(s) = 5 trial(s) of 1 valve(s), about 70 simulated s "
        "(about 70 s at ~1 wall s per simulated s, plus the fits)"
    ), lines
    assert not (tmp_path / "run" / "summary.json").exists()
