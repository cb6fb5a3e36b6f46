"""Runs that lose nothing: independent trials, manifests, exact reruns, atomic writes."""

import dataclasses
import json
import os

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.cli import main as cli
from drake_teleop.common import io
from drake_teleop.common.manifest import MANIFEST_FORMAT
from drake_teleop.mappings import DirectMapping
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.experiment_config import (
    SceneChoiceConfig,
    ValveExperimentConfig,
    dump_config,
    load_config,
)
from drake_teleop.tasks.valve.metrics import format_table
from drake_teleop.tasks.valve.trials import (
    TrialParams,
    sample_trials,
)

#: Metrics that depend on the machine's speed, not on the simulation.
_TIMING = ("wall", "real_time", "cpu", "eval_ms", "fit")


def _deterministic(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not any(t in k for t in _TIMING)}


@pytest.fixture(scope="module")
def failing_then_good(tmp_path_factory):
    """``valve --from-manifest`` of a hand-written manifest whose first trial cannot run (a
    negative friction scale makes make_config raise) and whose second can; then a rerun
    from the manifest that run wrote."""
    tmp = tmp_path_factory.mktemp("runs")
    scene = valve_scene.load_scene("default")
    good = sample_trials(1, seed=5)[0]
    bad = TrialParams(seed=1, valve_friction_scale=-1.0)
    config = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1), methods=["direct"])
    manifest = {
        "format": MANIFEST_FORMAT,
        "command": "valve",
        "options": {},
        "config": {
            "experiment_yaml": dump_config(config),
            "scene_yaml": yaml_dump_typed(scene),
            "trials": [bad.__dict__, good.__dict__],
        },
    }
    (tmp / "hand.json").write_text(json.dumps(manifest))
    a, b = tmp / "a", tmp / "b"
    rc_a = cli.main(["valve", "--from-manifest", str(tmp / "hand.json"), "--out", str(a)])
    rc_b = cli.main(
        ["valve", "--from-manifest", str(a / "manifest.json"), "--out", str(b), "--no-plots"]
    )
    return rc_a, rc_b, a, b


@pytest.mark.slow
def test_a_failing_trial_is_recorded_and_the_others_run(failing_then_good, capsys):
    rc_a, _, a, _ = failing_then_good
    assert rc_a == 3
    s = json.loads((a / "summary.json").read_text())
    assert s["complete"] is True  # every trial ran (one of them failed)
    failed, ok = s["trials"]
    assert failed["status"] == "failed" and ok["status"] == "ok"
    assert "valve_friction_scale" in failed["error"] and "\n" not in failed["error"]
    tb = (a / failed["traceback"]).read_text()
    assert tb.startswith("Traceback") and "make_config" in tb
    assert s["trial_counts"] == {"ok": 1, "failed": 1, "interrupted": 0, "not_run": 0}
    assert s["methods"]["direct"]["trials"] == 1
    assert (a / "logs" / "direct_trial1.npz").is_file()
    assert not (a / "logs" / "direct_trial0.npz").exists()
    assert (a / "fig6_direct.png").stat().st_size > 1000
    # The real-time factors come with the machine and the process layout they ran on.
    machine = s["machine"]
    # The default (auto) says which it chose and why: here the load decides.
    layout = machine["process_layout"]
    assert layout.startswith(("one process (auto: ", "two processes, one per side (auto: "))
    assert machine["cpus"] == os.cpu_count()
    assert machine["cpu_model"] not in ("", "unknown")
    footer = format_table(s).splitlines()[-1]
    assert machine["cpu_model"] in footer and footer.endswith(f"{layout})")


@pytest.mark.slow
def test_manifest_records_the_run(failing_then_good):
    _, _, a, _ = failing_then_good
    m = json.loads((a / "manifest.json").read_text())
    assert m["format"] == MANIFEST_FORMAT and m["command"] == "valve"
    assert m["status"] == "complete" and m["start_time"] <= m["end_time"]
    # The options given, and the whole config (YAML for the rerun, and as a mapping).
    assert m["options"]["from_manifest"].endswith("hand.json") and "method" not in m["options"]
    experiment = m["config"]["experiment"]
    assert experiment["methods"] == ["direct"] and experiment["scene"]["valves"] == 1
    assert experiment["output"]["out"] == str(a) and experiment["trials"] == 2
    rerun = load_config(m["config"]["experiment_yaml"], "manifest")
    assert dataclasses.asdict(rerun) == experiment
    assert [t["valve_friction_scale"] for t in m["config"]["trials"]][0] == -1.0
    assert m["config"]["scene"]["name"] == "default"
    assert m["seeds"]["trial_perturbations"] == [1, sample_trials(1, seed=5)[0].seed]
    v = m["versions"]
    assert v["numpy"] == np.__version__ and v["python"].count(".") == 2
    assert v["drake"] and v["torch"] and v["numba"] and v["drake_teleop"]
    assert m["machine"]["cpus"] == os.cpu_count()
    assert m["git"] is None or len(m["git"]["commit"]) == 40


@pytest.mark.slow
def test_rerun_from_manifest_reproduces_the_metrics(failing_then_good):
    _, rc_b, a, b = failing_then_good
    assert rc_b == 3
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    assert [t["status"] for t in sb["trials"]] == ["failed", "ok"]
    ma, mb = sa["trial_metrics"]["direct"][0], sb["trial_metrics"]["direct"][0]
    da, db = _deterministic(ma), _deterministic(mb)
    assert set(da) == set(db) and len(da) > 15
    for k, v in da.items():
        if isinstance(v, float):
            assert db[k] == pytest.approx(v, abs=1e-9), k
        else:
            assert db[k] == v, k
    with (
        np.load(a / "logs" / "direct_trial1.npz") as za,
        np.load(b / "logs" / "direct_trial1.npz") as zb,
    ):
        assert za["local_ee_pose"].shape == zb["local_ee_pose"].shape
        assert np.max(np.abs(za["remote_ee_pose"] - zb["remote_ee_pose"])) <= 1e-9


def test_atomic_writers_leave_the_old_file_when_a_write_fails(tmp_path):
    path = tmp_path / "summary.json"
    io.write_json_atomic(path, {"a": 1, "nan": float("nan")})
    assert json.loads(path.read_text()) == {"a": 1, "nan": None}

    class Boom:
        pass

    with pytest.raises(TypeError):
        io.write_json_atomic(path, {"bad": Boom()})  # fails while serialising
    assert json.loads(path.read_text()) == {"a": 1, "nan": None}

    npz = tmp_path / "log.npz"
    io.savez_atomic(npz, x=np.arange(3))

    class Bad:
        def __array__(self, *a, **k):
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        io.savez_atomic(npz, x=np.arange(5), y=Bad())
    with np.load(npz) as z:
        assert z["x"].tolist() == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.npz", "summary.json"]


def test_atomic_files_get_the_permissions_of_a_plain_write(tmp_path):
    old = os.umask(0o022)
    try:
        (tmp_path / "plain.txt").write_text("x")
        io.write_text_atomic(tmp_path / "atomic.txt", "x")
        DirectMapping.identity(3).save(tmp_path / "m.npz")
    finally:
        os.umask(old)
    want = (tmp_path / "plain.txt").stat().st_mode & 0o777
    assert want == 0o644
    for name in ("atomic.txt", "m.npz"):
        assert (tmp_path / name).stat().st_mode & 0o777 == want, name
