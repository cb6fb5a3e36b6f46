"""The NN mapping cache: only converged, re-checked entries; anything else is retrained.

Real training (the default valve scene's four grasp poses, ~5 s of CPU each), real files
and, for the concurrency check, two real processes filling one cache at once.
"""

import shutil
import subprocess
import sys
import warnings

import pytest

from drake_teleop.cli import main as cli
from drake_teleop.mappings import load_mapping
from drake_teleop.mappings.flow import mapping as flow
from drake_teleop.tasks.valve import fits as vm
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.scene.geometry import grasp_poses

SCENE = valve_scene.load_scene("default")
#: The scene of ``drake-teleop valve --trials 1``'s trial (seed 0), whose mapping it caches.
SCENE_TRIAL0 = valve_trials.perturb_scene(SCENE, valve_trials.sample_trials(1, 0)[0])


def _fit(cache, scene=SCENE, **settings):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m, info = vm.fit_mapping("nn", scene, cache_dir=cache, nn_settings=settings or None)
    cache_warnings = [str(w.message) for w in caught if issubclass(w.category, vm.CacheWarning)]
    return m, info, cache_warnings


def _fits(m, scene=SCENE) -> bool:
    from drake_teleop.mappings.base import mapping_errors

    ep, eq = mapping_errors(m, *grasp_poses(scene))
    return ep.mean() <= 1e-3 and eq.mean() <= 0.025


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A cache folder holding one entry, trained here."""
    cache = tmp_path_factory.mktemp("cache")
    m, info, warned = _fit(cache)
    assert not info["cached"] and not warned and m.fit_report.converged
    return cache, m, info


def _copy(trained, tmp_path):
    cache, _, info = trained
    dst = tmp_path / "cache"
    shutil.copytree(cache, dst)
    return dst, dst / info["path"].split("/")[-1]


@pytest.mark.slow
def test_a_converged_entry_is_reused_without_warning(trained, tmp_path):
    cache, path = _copy(trained, tmp_path)
    m, info, warned = _fit(cache)
    assert info["cached"] and info["path"] == str(path) and not warned
    assert _fits(m)
    # The key holds the scene, the settings and the versions.
    key = path.stem.removeprefix("flow_")
    assert key == vm.cache_key(SCENE, vm.NN_SETTINGS)
    assert key.endswith(vm.versions_hash())


@pytest.mark.slow
def test_a_corrupt_entry_is_one_warning_and_a_retraining(trained, tmp_path):
    cache, path = _copy(trained, tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # truncated, as by a crash of a non-atomic writer
    m, info, warned = _fit(cache)
    assert len(warned) == 1 and "corrupt" in warned[0] and "retraining" in warned[0]
    assert "\n" not in warned[0]
    assert not info["cached"] and _fits(m)
    assert load_mapping(path).fit_report.converged  # replaced by a whole, good entry


def test_an_unconverged_mapping_is_never_stored(tmp_path):
    m, info, warned = _fit(tmp_path, max_steps=3)
    assert not m.fit_report.converged
    assert info["path"] is None and list(tmp_path.iterdir()) == []
    assert len(warned) == 1 and "did not converge; not cached" in warned[0]


@pytest.mark.slow
def test_an_unconverged_entry_is_rejected(trained, tmp_path):
    # As an older drake_teleop stored them: a converged-looking name, converged = False.
    cache, path = _copy(trained, tmp_path)
    bad = load_mapping(path)
    bad.fit_report.converged = False
    bad.save(path, overwrite=True)
    m, info, warned = _fit(cache)
    assert len(warned) == 1 and "unconverged" in warned[0]
    assert not info["cached"] and load_mapping(path).fit_report.converged


@pytest.mark.slow
def test_an_entry_that_misses_the_grasp_poses_is_rejected(trained, tmp_path):
    # Another scene's mapping filed (name and record) under this scene's key: the errors at
    # this scene's grasp poses, checked again after loading, catch it.
    cache, path = _copy(trained, tmp_path)
    other = valve_trials.perturb_scene(
        SCENE, valve_trials.TrialParams(seed=9, position_noise_m=0.03, angle_noise_deg=10)
    )
    key = vm.cache_key(other, vm.NN_SETTINGS)
    m = load_mapping(path)
    m.fit_report.extra["cache"]["key"] = key
    m.save(cache / f"flow_{key}.npz")
    assert not _fits(m, other)
    m2, info, warned = _fit(cache, other)
    assert len(warned) == 1 and "does not fit the grasp poses" in warned[0]
    assert not info["cached"] and _fits(m2, other)


@pytest.mark.slow
def test_a_foreign_file_is_rejected(trained, tmp_path):
    from drake_teleop.mappings import DirectMapping

    cache, path = _copy(trained, tmp_path)
    DirectMapping.identity(3).save(path, overwrite=True)
    _, info, warned = _fit(cache)
    assert len(warned) == 1 and "foreign" in warned[0] and not info["cached"]


@pytest.mark.slow
def test_a_stale_entry_from_other_training_code_is_retrained(trained, tmp_path, monkeypatch):
    cache, old = _copy(trained, tmp_path)
    # The cache reads the training code's version where it imported it.
    monkeypatch.setattr(vm, "TRAINING_VERSION", flow.TRAINING_VERSION + 1)
    m, info, warned = _fit(cache)
    assert len(warned) == 1 and "stale" in warned[0] and str(old) in warned[0]
    assert not info["cached"] and info["path"] != str(old)
    assert not old.exists()  # replaced by the new version's entry
    new = load_mapping(info["path"])
    assert new.fit_report.extra["cache"]["versions"]["training"] == vm.TRAINING_VERSION
    # and the new entry is reused by the new version without a warning
    _, info2, warned2 = _fit(cache)
    assert info2["cached"] and not warned2


@pytest.mark.slow
def test_an_entry_of_the_older_cache_layout_is_stale(trained, tmp_path):
    cache, path = _copy(trained, tmp_path)
    old = cache / f"flow_{vm.scene_hash(SCENE, vm.NN_SETTINGS)}.npz"  # the name before v2
    path.rename(old)
    m, info, warned = _fit(cache)
    assert len(warned) == 1 and "stale: an older cache layout" in warned[0]
    assert not info["cached"] and _fits(m)
    assert not old.exists() and [p.name for p in cache.iterdir()] == [path.name]


_RACE = """
import sys, time, warnings
from pathlib import Path
from drake_teleop.tasks.valve import fits as vm, scene as valve_scene
from drake_teleop.tasks.valve.scene.geometry import grasp_poses
from drake_teleop.mappings import load_mapping
cache, go = Path(sys.argv[1]), Path(sys.argv[2])
scene = valve_scene.load_scene("default")
while not go.exists():
    time.sleep(0.01)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    m, info = vm.fit_mapping("nn", scene, cache_dir=cache)
bad = [str(w.message) for w in caught if issubclass(w.category, vm.CacheWarning)]
assert not bad, bad
assert m.fit_report.converged
# Hammer the same entry: every store is atomic, so every read in between is whole.
local, remote = grasp_poses(scene)
path = Path(info["path"])
for _ in range(40):
    assert vm._store(m, path, vm.cache_key(scene, vm.NN_SETTINGS), local, remote)
    got, why = vm.check_entry(path, vm.cache_key(scene, vm.NN_SETTINGS), local, remote,
                              vm.NN_SETTINGS)
    assert got is not None, why
print("ok", info["cached"])
"""


@pytest.mark.slow
def test_two_processes_fill_one_cache_at_once(tmp_path):
    cache, go = tmp_path / "cache", tmp_path / "go"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _RACE, str(cache), str(go)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    go.touch()
    results = [p.communicate(timeout=600) for p in procs]
    for p, (out, err) in zip(procs, results, strict=True):
        assert p.returncode == 0, err
        assert out.startswith("ok")
    # One entry, whole; no temporary file left behind; a third run reuses it silently.
    entries = sorted(cache.iterdir())
    assert [e.name for e in entries] == [f"flow_{vm.cache_key(SCENE, vm.NN_SETTINGS)}.npz"]
    m, info, warned = _fit(cache)
    assert info["cached"] and not warned and _fits(m)


@pytest.mark.slow
def test_cache_list_and_clear(trained, tmp_path, capsys, monkeypatch):
    cache, path = _copy(trained, tmp_path)
    (cache / "flow_0000000000000000_00000000.npz").write_bytes(b"not a zip")
    shutil.copy(path, cache / "flow_1111111111111111.npz")  # named as before cache version 2
    (cache / "notes.txt").write_text("mine")  # not a cache file: never deleted
    assert cli.main(["cache", "list", "--dir", str(cache)]) == 0
    out = capsys.readouterr().out
    assert "3 entries" in out and f"{path.name}" in out
    lines = {ln.split()[0]: ln for ln in out.splitlines()[1:]}
    assert lines[path.name].rstrip().endswith("ok")
    assert "corrupt" in lines["flow_0000000000000000_00000000.npz"]
    assert "stale: an older cache layout" in lines["flow_1111111111111111.npz"]
    # Asked, and answered no: nothing deleted.
    monkeypatch.setattr("sys.stdin.isatty", lambda: True)
    monkeypatch.setattr("builtins.input", lambda prompt: "n")
    assert cli.main(["cache", "clear", "--dir", str(cache)]) == 0
    assert path.exists()
    # Not a terminal and no --yes: refused, exit 2.
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    assert cli.main(["cache", "clear", "--dir", str(cache)]) == 2
    assert "--yes" in capsys.readouterr().err and path.exists()
    assert cli.main(["cache", "clear", "--dir", str(cache), "--yes"]) == 0
    assert sorted(p.name for p in cache.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_two_valve_runs_started_together_share_one_cache(tmp_path):
    import json
    import os

    cache = tmp_path / "cache"
    env = {**os.environ, "DRAKE_TELEOP_CACHE": str(cache), "OMP_NUM_THREADS": "1"}
    args = ["valve", "--method", "nn", "--trials", "1", "--valves", "1", "--no-plots"]
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "drake_teleop.cli.main",
                *args,
                "--out",
                str(tmp_path / f"run{i}"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for i in range(2)
    ]
    for p in procs:
        _, err = p.communicate(timeout=900)
        assert p.returncode == 0, err
        assert "CacheWarning" not in err and "Traceback" not in err
    assert [e.name for e in cache.iterdir()] == [
        f"flow_{vm.cache_key(SCENE_TRIAL0, vm.NN_SETTINGS)}.npz"
    ]
    for i in range(2):
        s = json.loads((tmp_path / f"run{i}" / "summary.json").read_text())
        assert s["complete"] and s["trials"][0]["status"] == "ok"
        assert s["trial_metrics"]["nn"][0]["fit"]["converged"]
    m, info, warned = _fit(cache, SCENE_TRIAL0)
    assert info["cached"] and not warned
