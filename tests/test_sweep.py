"""``drake-teleop sweep``: spec checks, the task grid, and a real sweep on a local Dask
cluster of two workers (results rows, resume, a failing trial, equality with ``valve``)."""

import dataclasses
import json
import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from drake_teleop.cli import main as cli
from drake_teleop.sweep.grid_keys import ALIASES, CONFIG_PATHS, SweepSpecError, grid_key
from drake_teleop.sweep.results import compare_summaries
from drake_teleop.sweep.sweep import (
    _fit_key,
    expand,
)
from drake_teleop.sweep.sweep_config import check_spec, load_sweep_spec, sweep_plan
from drake_teleop.tasks.pick.trials import sample_task_trials, trials_plan
from drake_teleop.tasks.schema import TASK_DIR, load_task
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.experiment_config import (
    OPTIONS,
    OutputConfig,
    SceneChoiceConfig,
    ValveExperimentConfig,
    apply_options,
)

ROOT = Path(__file__).resolve().parents[1]

BAD_SPECS = [
    ({"nme": "x"}, "unknown key 'nme'"),
    ({"trials": 0}, "trials must be an integer >= 1"),
    ({"trials": "3"}, "trials must be an integer >= 1"),
    ({"seed": -1}, "seed must be an integer >= 0"),
    ({"methods": ["iterative", "svm"]}, "unknown method 'svm'"),
    ({"methods": []}, "methods must be a non-empty list"),
    ({"scene": "nowhere"}, "unknown valve scene 'nowhere'"),
    ({"scene": "missing.yaml"}, "no valve scene file"),
    ({"valves": 5}, "valves: 5 but scene"),
    ({"grid": {"mu": [0.4, 1.5]}}, "grid: mu = 1.5: fit.iterative.mu: must be < 1.0"),
    ({"grid": {"mu": ["a"]}}, "fit.iterative.mu: must be a number"),
    ({"grid": {"fit.iterative.mu": [1.5]}}, "fit.iterative.mu: must be < 1.0"),
    ({"grid": {"mu": [float("nan")]}}, "must be finite"),
    ({"grid": {"mu": []}}, "grid: mu must be a non-empty list"),
    ({"grid": {"mu": 0.4}}, "grid: mu must be a non-empty list"),
    ({"grid": {"mu": [0.4, 0.4]}}, "lists a value twice"),
    ({"grid": {"coupling_layers": [0]}}, "fit.nn.coupling_layers: must be >= 1"),
    ({"grid": {"hidden_units": [2.5]}}, "must be an integer"),
    ({"grid": {"polish": [1]}}, "must be true or false"),
    ({"grid": {"lambdas": [[0.1, 0.2]]}}, "must be a list of 3 finite numbers"),
    ({"grid": {"trials": [1, 2]}}, "use the top-level 'trials'"),
    ({"grid": {"out": ["x"]}}, "cannot be swept"),
    ({"grid": {"remote": ["lcm"]}}, "cannot be swept"),
    ({"grid": {"interfaces.remote.kind": ["lcm"]}}, "cannot be swept"),
    ({"grid": {"run.parallel_sides": [True]}}, "run.parallel_sides cannot be swept"),
    ({"grid": {"parallel_sides": [True]}}, "parallel_sides cannot be swept"),
    ({"grid": {"valves": [1, 2]}}, "use the top-level 'valves'"),
    ({"grid": {"warp_speed": [1]}}, "unknown key 'warp_speed'"),
    ({"grid": {"link.channel.delay_ms": [1]}}, "nearest: link.channel.delay_s"),
    ({"grid": {"fit.mu": [0.5]}}, "nearest: fit.iterative.mu"),
    ({"grid": {"no_cache": ["yes"]}}, "no_cache = 'yes': must be true or false"),
    ({"grid": {"output.use_cache": ["yes"]}}, "output.use_cache: must be true or false"),
    ({"grid": {"local_joint_damping": [-0.5]}}, "run.local_joint_damping: must be finite"),
    ({"grid": {"local_posture_stiffness": [float("inf")]}}, "(--local-posture-stiffness)"),
    ({"grid": {"operator.kind": ["robot"]}}, "operator.kind: must be one of ideal, camera"),
    ({"grid": {"loss": [0.9], "burst": [3.0]}}, "link.channel.loss: 0.9 with bursts of 3.0"),
    ({"grid": "mu"}, "grid must be a mapping"),
    ("just text", "expected a mapping"),
    ({"task": "no_such_task"}, "task 'no_such_task': unknown task 'no_such_task'; shipped"),
    ({"task": "large"}, "task 'large': unknown task 'large'"),  # a scene, not a task
    ({"task": "missing.yaml"}, "task 'missing.yaml': no task file at"),
    ({"task": 3}, "task must be a task name, a YAML path or a list of them"),
    ({"task": []}, "task must be a task name"),
    ({"task": "valve", "scene": "default"}, "task and scene both given: give one"),
    ({"task": ["valve", "pick_place"]}, "'valve' is a valve task and 'pick_place' a pick-and"),
    ({"task": "pick_place", "valves": 1}, "valves: 'pick_place' is a pick-and-place task"),
    (
        {"task": "peg_in_hole", "grid": {"link.channel.delay_s": [0.1]}},
        "grid: link.channel.delay_s cannot be swept with the pick-and-place task 'peg_in_hole'",
    ),
    ({"task": "pick_place", "grid": {"mu": [0.4]}}, "its runner takes only operator.speed_scale"),
    ({"task": "pick_place", "grid": {"operator.speed_scale": [0]}}, "= 0: must be a finite num"),
    ({"task": "pick_place", "grid": {"operator.speed_scale": [True]}}, "must be a finite number"),
    ({"task": "pick_place", "grid": {"operator.stiffness_scale": []}}, "must be a non-empty list"),
    ({"task": "pick_place", "methods": ["svm"]}, "unknown method 'svm'"),
    ({"task": "pick_place", "trials": 10**9}, "3,000,000,000 pick-and-place trial(s)"),
    ({"scene": "pick_place"}, "(a pick-and-place task: give it as task:)"),
    ({"grid": {"operator.speed_scale": [1.2]}}, "unknown key 'operator.speed_scale'"),
]


@pytest.mark.parametrize(("raw", "fragment"), BAD_SPECS)
def test_bad_specs_are_one_line_errors(raw, fragment):
    with pytest.raises(SweepSpecError) as e:
        check_spec(raw, base=ROOT)
    message = str(e.value)
    assert fragment in message and "\n" not in message


def test_bad_spec_file_exits_2_before_any_trial(tmp_path, capsys):
    spec = tmp_path / "bad.yaml"
    spec.write_text("name: x\ngrid:\n  mu: [2.0]\n")
    out = tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("drake-teleop sweep: error: ") and "mu" in err and str(spec) in err
    assert len(err.splitlines()) == 1
    assert not out.exists()  # nothing ran, nothing written
    (tmp_path / "broken.yaml").write_text("grid: [mu: 1\n")
    assert cli.main(["sweep", str(tmp_path / "broken.yaml")]) == 2
    assert "broken.yaml is not a valid sweep spec: line 2" in capsys.readouterr().err
    assert cli.main(["sweep", str(spec), "--workers", "0"]) == 2


def test_fit_axis_collapses_for_methods_without_it_and_trials_follow_valve_seeds():
    spec = check_spec(
        {
            "methods": ["iterative", "nn", "direct"],
            "trials": 2,
            "seed": 5,
            "grid": {"mu": [0.4, 0.6], "coupling_layers": [2, 4, 6]},
        },
        base=ROOT,
    )
    tasks = expand(spec)
    count = {m: sum(t["method"] == m for t in tasks) for m in spec.methods}
    # mu is an iterative parameter, coupling_layers an NN one; direct has neither.
    assert count == {"iterative": 2 * 2, "nn": 3 * 2, "direct": 1 * 2}
    assert len({t["trial_id"] for t in tasks}) == len(tasks)
    it = [t for t in tasks if t["method"] == "iterative"]
    assert {t["config"].fit.iterative.mu for t in it} == {0.4, 0.6}
    # The fit options are what differs from the default fit (mu 0.6 is the default).
    assert {json.dumps(t["fit_options"]["iterative"]) for t in it} == {'{"mu": 0.4}', "{}"}
    assert all(t["config"].fit.nn.coupling_layers in (2, 4, 6) for t in tasks)
    # Trial k of every grid point is trial k of `valve --trials 2 --seed 5`.
    assert {t["trial"] for t in tasks} == {0, 1}
    assert valve_trials.sample_trials(2, 5)[1].seed != valve_trials.sample_trials(2, 5)[0].seed


def test_nn_fits_are_shared_by_grid_points_that_do_not_change_the_fit():
    spec = check_spec(
        {"methods": ["nn"], "trials": 2, "grid": {"no_cache": [False], "max_steps": [50, 80]}},
        base=ROOT,
    )
    tasks = expand(spec)
    keys = {_fit_key(t) for t in tasks}
    # Two fit settings x two trial perturbations: four variants, one fit each.
    assert len(tasks) == 4 and len(keys) == 4
    same = check_spec({"methods": ["nn"], "trials": 1}, base=ROOT)
    assert _fit_key(expand(same)[0]) == _fit_key(
        expand(check_spec({"methods": ["nn"], "trials": 1, "valves": 1}, base=ROOT))[0]
    )  # turning fewer valves changes the trial, not the scene variant the NN is fitted on


def test_shipped_studies_load():
    table2 = load_sweep_spec(ROOT / "studies" / "table2.yaml")
    assert (table2.trials, table2.seed, table2.valves, table2.grid) == (10, 0, None, {})
    assert len(expand(table2)) == 30
    example = load_sweep_spec(ROOT / "studies" / "example.yaml")
    assert len(expand(example)) == 3 * (2 + 1 + 1)


_SHIPPED = sorted((ROOT / "studies").glob("*.yaml"))


def test_the_deviations_studies_are_shipped():
    assert {p.stem for p in _SHIPPED} >= {
        "table2",
        "controller_ablation",
        "camera_table2",
        "camera_sensitivity",
        "reference_rate",
        "eval_latency",
    }


@pytest.mark.parametrize("path", _SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_study_loads_and_each_grid_point_is_a_different_run(path):
    """A shipped spec must not go stale: it loads and validates against the current
    config (no trial runs), its keys are config paths, its name is its file's, its
    header's command runs it, and no two grid points of a method give the same config."""
    spec = load_sweep_spec(path)
    assert spec.name == path.stem
    assert f"drake-teleop sweep studies/{path.name}" in path.read_text()
    assert set(spec.grid) <= set(CONFIG_PATHS), "shipped specs use config paths"
    by_method: dict[str, list] = {}
    for task in expand(spec):
        if task["trial"] == 0:
            by_method.setdefault(task["method"], []).append(repr(task["config"]))
    for method, configs in by_method.items():
        assert len(set(configs)) == len(configs), f"{path.name}: {method} repeats a run"


def test_old_keys_are_aliases_of_config_paths():
    """A spec of option names gives the same trials (the same configs) as one of paths."""
    old = check_spec(
        {
            "methods": ["iterative", "nn"],
            "grid": {"mu": [0.4], "delay_ms": [50], "perception_scale": [2.0]},
        },
        base=ROOT,
    )
    new = check_spec(
        {
            "methods": ["iterative", "nn"],
            "grid": {
                "fit.iterative.mu": [0.4],
                "link.channel.delay_s": [0.05],
                "operator.camera.error_scale": [2.0],
            },
        },
        base=ROOT,
    )
    a, b = expand(old), expand(new)
    assert [t["config"] for t in a] == [t["config"] for t in b]
    assert a[0]["config"].link.channel.delay_s == 50 * 1e-3
    assert ALIASES["position_tolerance"][0] == (
        "fit.iterative.position_tolerance",
        "fit.nn.position_tolerance",
    )


def test_phase_forces_are_mean_and_std_across_trials():
    from drake_teleop.sweep.results import phase_forces

    got = phase_forces(
        [
            {"force_mean_n": 1.0, "force_by_phase_n": {"approach": 1.0, "turn": 2.0}},
            {"force_mean_n": 3.0, "force_by_phase_n": {"approach": 4.0}},
        ]
    )
    assert list(got) == ["task", "approach", "turn"]
    assert got["task"] == {"mean": 2.0, "std": 1.0, "trials": 2}
    assert got["approach"] == {"mean": 2.5, "std": 1.5, "trials": 2}
    assert got["turn"] == {"mean": 2.0, "std": 0.0, "trials": 1}


def _same(a, b):
    """Recursively equal to 1e-9, skipping wall-clock fields."""
    diffs, _ = compare_summaries(a, b)
    assert not diffs, diffs


def test_compare_summaries_finds_what_differs_and_skips_the_clock():
    a = {"force": [1.0, float("nan")], "trial": {"seed": 3, "wall_time_s": 9.0}, "ok": True}
    assert compare_summaries(a, a) == ([], 4)  # the wall time is not compared
    b = {"force": [1.0 + 2e-9, float("nan")], "trial": {"seed": 4, "wall_time_s": 1.0}}
    diffs, n = compare_summaries(a, b)
    assert n == 3 and len(diffs) == 3
    assert any(d.startswith(".force[0]: 1.0 != 1.000000002") for d in diffs)
    assert any(d.startswith(": keys ['ok']") for d in diffs)
    assert any(d == ".trial.seed: 3 != 4" for d in diffs)
    assert compare_summaries([1.0], [1.0 + 5e-10])[0] == []  # within 1e-9


@pytest.mark.slow
def test_sweep_on_two_workers_records_resumes_and_equals_valve(tmp_path, capsys):
    from drake_teleop.tasks.valve.experiment import run_experiment

    spec = tmp_path / "small.yaml"
    spec.write_text(
        "name: small\nscene: default\nmethods: [iterative, direct]\ntrials: 2\nseed: 0\nvalves: 1\n"
    )
    out = tmp_path / "out"
    tasks = expand(load_sweep_spec(spec))
    assert len(tasks) == 4
    # Make one trial raise: its logs folder is taken by a file.
    broken = next(t for t in tasks if t["method"] == "iterative" and t["trial"] == 1)
    folder = out / "trials" / f"iterative-001-{broken['trial_id']}"
    folder.mkdir(parents=True)
    (folder / "logs").write_text("not a folder")
    (out / "spec.json").write_text(json.dumps(load_sweep_spec(spec).as_dict(), indent=2))

    rc = cli.main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--no-progress"])
    printed = capsys.readouterr().out
    assert rc == 3, printed  # some trials failed
    rows = pd.read_parquet(out / "results.parquet")
    assert len(rows) == 4 and len(pd.read_csv(out / "results.csv")) == 4
    by_id = rows.set_index("trial_id")
    assert by_id.loc[broken["trial_id"], "status"] == "failed"
    assert "FileExistsError" in by_id.loc[broken["trial_id"], "error"]
    assert (folder / "traceback.txt").read_text().count("Traceback") == 1
    ok = rows[rows.status == "ok"]
    assert len(ok) == 3 and (ok.all_remote_turned == True).all()  # noqa: E712
    assert set(rows.worker) <= {"0", "1"} and (rows.wall_s > 0).all()

    # The same trials through `valve`'s code path, in this process.
    config = ValveExperimentConfig(
        scene=SceneChoiceConfig(valves=1),
        methods=["iterative", "direct"],
        trials=2,
        seed=0,
        output=OutputConfig(out=str(tmp_path / "valve"), plots=False),
    )
    ref = run_experiment(config, progress=False)
    for t in tasks:
        if t is broken:
            continue
        f = out / "trials" / f"{t['method']}-{t['trial']:03d}-{t['trial_id']}" / "summary.json"
        mine = json.loads(f.read_text())["trial_metrics"][t["method"]][0]
        _same(mine, ref["trial_metrics"][t["method"]][t["trial"]])

    # Resume: nothing runs again, the rows stay as they were.
    assert cli.main(["sweep", str(spec), "--out", str(out), "--no-progress"]) == 3
    assert "0 run, 4 already done" in capsys.readouterr().out
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), rows)

    # Fix the cause, retry the failed trial: four ok rows, the three others unchanged.
    (folder / "logs").unlink()
    rc = cli.main(
        ["sweep", str(spec), "--out", str(out), "--retry-failed", "--no-progress", "--workers", "1"]
    )
    assert rc == 0 and "1 run, 3 already done" in capsys.readouterr().out
    again = pd.read_parquet(out / "results.parquet").set_index("trial_id")
    assert (again.status == "ok").all() and len(again) == 4
    kept = ok.set_index("trial_id")
    # Same values; a column's dtype may change once no row of it is missing (object -> bool).
    pd.testing.assert_frame_equal(again.loc[kept.index, kept.columns], kept, check_dtype=False)
    assert not (folder / "traceback.txt").exists()

    # The aggregate is valve's summary of the same trials.
    agg = {r["method"]: r for r in json.loads((out / "aggregate.json").read_text())}
    for method in ("iterative", "direct"):
        _same(agg[method]["summary"], ref["methods"][method])
    assert "| default | iterative |" in (out / "aggregate.md").read_text()
    for method in ("iterative", "direct"):
        turn = [t["force_by_phase_n"]["turn"] for t in ref["trial_metrics"][method]]
        got = agg[method]["force_by_phase_n"]["turn"]
        assert math.isclose(got["mean"], sum(turn) / 2) and got["trials"] == 2
        assert math.isclose(got["std"], abs(turn[0] - turn[1]) / 2)
    assert "Operator force per phase of the script" in (out / "aggregate.md").read_text()

    # A folder holding another sweep is refused.
    other = tmp_path / "other.yaml"
    shutil.copy(spec, other)
    other.write_text(other.read_text().replace("trials: 2", "trials: 3"))
    assert cli.main(["sweep", str(other), "--out", str(out)]) == 2
    assert "holds another sweep" in capsys.readouterr().err


#: A valid non-default value of every sweepable valve option (its old grid key). A new
#: valve option makes the test below fail until it is listed here, so no grid key is
#: silently ignored.
_SAMPLE_VALUES = {
    "no_cache": True,
    "reference_rate_hz": 250.0,
    "eval_latency": "5",
    "operator": "camera",
    "perception_scale": 2.0,
    "local_joint_damping": 0.3,
    "local_posture_stiffness": 0.0,
    "local_robot": "arm6",
    "remote_robot": "arm6",
    "delay_ms": 50.0,
    "jitter_ms": 5.0,
    "loss": 0.1,
    "burst": 3.0,
    "outage": ["10:1", "20:0.5"],
    "feedback": "full",
    "contact_approximation": "tamsi",
}


def test_every_sweepable_valve_option_reaches_the_trial():
    sweepable = set()
    for dest in OPTIONS:
        try:
            grid_key(dest)
        except SweepSpecError:
            continue
        sweepable.add(dest)
    assert sweepable == set(_SAMPLE_VALUES), "list a sample value for each valve option"
    default = ValveExperimentConfig()
    for dest, value in _SAMPLE_VALUES.items():
        config = ValveExperimentConfig()
        grid_key(dest).set(config, value)
        assert config != default, f"{dest} = {value!r} does not change the trial's config"
        # The same as the option on the command line.
        assert config == apply_options(default, {dest: value}), dest


def test_a_robot_axis_is_checked_against_every_scene():
    spec = check_spec(
        {"methods": ["direct"], "grid": {"remote_robot": ["panda", "arm6"]}}, base=ROOT
    )
    assert len(expand(spec)) == 2
    with pytest.raises(SweepSpecError, match="no_such_robot"):
        check_spec({"grid": {"remote_robot": ["no_such_robot"]}}, base=ROOT)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--record-rate-hz", "30"], "--record-rate-hz needs --record"),
        (["--cameras", "all"], "--cameras needs --record"),
        (["--record", "--record-rate-hz", "0"], "--record-rate-hz must be in (0, 1000]"),
        (["--record-to", "somewhere"], "--record-to is not an option of this command"),
    ],
)
def test_bad_record_options_exit_2_before_any_trial(tmp_path, capsys, extra, message):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: s\nmethods: [direct]\ntrials: 1\nvalves: 1\n")
    out = tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
def test_a_recorded_sweep_trial_is_an_episode_in_its_folder(tmp_path, capsys):
    """``sweep --record``: the trial's folder holds its own LeRobot dataset, one episode
    as long as the trial's simulation, named in the trial's row."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from drake_teleop.recording.dataset import REPO_ID, read_episode_metadata

    spec = tmp_path / "one.yaml"
    spec.write_text("name: one\nscene: default\nmethods: [direct]\ntrials: 1\nseed: 0\nvalves: 1\n")
    out = tmp_path / "out"
    argv = ["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress"]
    assert cli.main([*argv, "--record", "--record-rate-hz", "10"]) == 0, capsys.readouterr()
    (row,) = pd.read_parquet(out / "results.parquet").to_dict("records")
    assert row["status"] == "ok" and row["episode_index"] == 0
    folder = out / row["dataset"]
    assert folder.parent.name.startswith("direct-000-") and folder.name == "dataset"
    ds = LeRobotDataset(REPO_ID, root=folder, video_backend="pyav")
    assert ds.num_episodes == 1 and ds.fps == 10
    # The episode covers the trial's simulation: the task and half a second after it.
    t_end = row["sim_time_s"] + 0.5
    assert ds.num_frames == int(math.floor(t_end * 10 + 1e-9)) + 1
    (meta,) = read_episode_metadata(folder)
    assert meta["method"] == "direct" and meta["success"] is bool(row["all_remote_turned"])
    assert meta["trial_index"] == 0 and meta["record"]["rate_hz"] == 10.0


def _without_scene_name(config):
    return dataclasses.replace(config, scene=dataclasses.replace(config.scene, name=""))


def test_a_valve_task_sweeps_exactly_as_its_scene(tmp_path):
    base = {"methods": ["iterative", "nn", "direct"], "trials": 2, "seed": 3, "valves": 2}
    grid = {"mu": [0.4, 0.5], "delay_ms": [0.0, 20.0]}
    by_task = check_spec({**base, "task": "valve_large", "grid": grid}, base=ROOT)
    by_scene = check_spec({**base, "scene": "large", "grid": grid}, base=ROOT)
    assert by_task.runner == "valve" and by_task.scenes == ["valve_large"]
    a, b = expand(by_task), expand(by_scene)
    assert len(a) == len(b) == (2 * 2 + 2 + 2) * 2
    for x, y in zip(a, b, strict=True):
        assert (x["method"], x["point"], x["trial"]) == (y["method"], y["point"], y["trial"])
        assert x["fit_options"] == y["fit_options"]
        # The same trial config; only the scene's reference differs.
        assert x["config"].scene.name == "valve_large" and y["config"].scene.name == "large"
        assert _without_scene_name(x["config"]) == _without_scene_name(y["config"])
    # The task's scene is the shipped scene (its name aside).
    task_scene = valve_scene.load_scene("valve_large")
    assert dataclasses.replace(task_scene, name="large") == valve_scene.load_scene("large")
    # task: and scene: naming the task are the same sweep (a folder of one resumes the other).
    assert by_task.as_dict() == check_spec({**base, "scene": "valve_large", "grid": grid}).as_dict()
    # A task file, relative to the spec's folder, and a list.
    (tmp_path / "mine.yaml").write_text((TASK_DIR / "valve_large.yaml").read_text())
    (tmp_path / "spec.yaml").write_text("task: [mine.yaml, valve]\nmethods: [direct]\n")
    spec = load_sweep_spec(tmp_path / "spec.yaml")
    assert spec.scenes == [str(tmp_path / "mine.yaml"), "valve"]
    assert valve_scene.load_scene(spec.scenes[0]) == task_scene


def test_a_pick_task_sweep_has_the_run_commands_trials_and_scales_them_by_the_grid():
    spec = check_spec(
        {
            "task": "peg_in_hole",
            "methods": ["direct", "iterative"],
            "trials": 3,
            "seed": 7,
            "grid": {"operator.speed_scale": [1.0, 1.5], "operator.stiffness_scale": [2.0]},
        },
        base=ROOT,
    )
    assert spec.runner == "pick" and spec.as_dict()["task"] == ["peg_in_hole"]
    assert "scene" not in spec.as_dict() and "valves" not in spec.as_dict()
    tasks = expand(spec)
    assert len(tasks) == 2 * 2 * 3 and len({t["trial_id"] for t in tasks}) == len(tasks)
    drawn = sample_task_trials(3, 7)  # drake-teleop run peg_in_hole --trials 3 --seed 7
    for t in tasks:
        assert t["config"] is None and _fit_key(t) is None  # each trial fits its own
        d = drawn[t["trial"]]
        p = t["pick"]
        assert p["seed"] == d.seed and p["position_noise_m"] == d.position_noise_m
        speed = t["point"]["operator.speed_scale"]
        assert p["operator_speed_scale"] == pytest.approx(d.operator_speed_scale * speed)
        assert p["operator_stiffness_scale"] == pytest.approx(d.operator_stiffness_scale * 2.0)
    # Its plan: the task's nominal simulated time per trial.
    plan = sweep_plan(spec)
    one = trials_plan(load_task("peg_in_hole"), "x", 1).amount
    assert plan.amount == pytest.approx(len(tasks) * one)


def test_a_pick_sweep_refuses_record_in_one_line(tmp_path, capsys):
    spec = tmp_path / "s.yaml"
    spec.write_text("task: pick_place\nmethods: [direct]\n")
    out = tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--record"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--record:" in err and "pick-and-place task" in err and len(err.splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_a_pick_task_sweep_on_one_worker_aggregates_its_placement_error(tmp_path, capsys):
    spec = tmp_path / "peg.yaml"
    spec.write_text("name: peg\ntask: peg_in_hole\nmethods: [direct]\ntrials: 1\n")
    out = tmp_path / "out"
    argv = ["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress"]
    assert cli.main(argv) == 0, capsys.readouterr()
    (row,) = pd.read_parquet(out / "results.parquet").to_dict("records")
    assert row["status"] == "ok" and row["scene"] == "peg_in_hole" and row["method"] == "direct"
    # The trial's folder holds the pick-and-place runner's summary of its one trial.
    folder = out / "trials" / f"direct-000-{row['trial_id']}"
    trial = json.loads((folder / "summary.json").read_text())
    assert trial["runner"] == "pick-and-place" and trial["trial_counts"]["ok"] == 1
    metrics = trial["trial_metrics"]["direct"][0]
    assert row["placement_error_m"] == metrics["placement_error_m"]
    (group,) = json.loads((out / "aggregate.json").read_text())
    s = group["summary"]
    assert group["ok"] == 1 and group["failed"] == 0
    # The nominal peg goes into its hole: within the task's tolerance, not exactly.
    assert 0.0 < s["placement_error_m"]["mean"] == metrics["placement_error_m"] < 0.01
    assert s["success_rate"] == float(metrics["success"])
    assert s["duration_s"]["mean"] == metrics["duration_s"] > 0
    assert s["interaction_force_n"]["mean"] == metrics["interaction_force_n"] > 0
    table = (out / "aggregate.md").read_text()
    assert "| task | method | ok | failed |" in table and "remote placement error (m)" in table
    assert "| peg_in_hole | direct | 1 | 0 |" in table
    # Run again: nothing to do, the aggregate the same.
    assert cli.main(argv) == 0
    assert "1 already done" in capsys.readouterr().out
