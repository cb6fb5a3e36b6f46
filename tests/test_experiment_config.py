"""The valve experiment's config: its defaults, YAML round trips, ``--print-config`` and
``--config``, options over a config, one-line errors naming the config path, and the
config a manifest records (nothing here simulates)."""

import argparse
import dataclasses
import inspect
import json

import pytest
from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.cli import main as cli
from drake_teleop.cli import valve as valve_command
from drake_teleop.common.config_paths import (
    get_path,
    leaf_paths,
    set_path,
)
from drake_teleop.common.errors import ConfigError
from drake_teleop.common.manifest import MANIFEST_FORMAT
from drake_teleop.mappings import (
    FlowMapping,
    IterativeMapping,
)
from drake_teleop.tasks.valve import fits
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.config_checks import validate_config
from drake_teleop.tasks.valve.experiment_config import (
    OPTIONS,
    IterativeFitConfig,
    NNFitConfig,
    ValveExperimentConfig,
    apply_options,
    dump_config,
    fit_overrides,
    flag_of,
    load_config,
)
from drake_teleop.tasks.valve.trials import sample_trials


def _print_config(capsys, *argv) -> str:
    capsys.readouterr()
    assert cli.main(["valve", "--print-config", *argv]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return out


def _signature_defaults(fit) -> dict:
    return {
        n: p.default
        for n, p in inspect.signature(fit).parameters.items()
        if p.default is not inspect.Parameter.empty
    }


def test_fit_defaults_are_the_fit_constants_over_the_fits_own_defaults():
    for cls, fit, constants in (
        (IterativeFitConfig, IterativeMapping.fit, fits.ITERATIVE_SETTINGS),
        (NNFitConfig, FlowMapping.fit, fits.NN_SETTINGS),
    ):
        merged = {**_signature_defaults(fit), **constants}
        for f in dataclasses.fields(cls):
            want = merged[f.name]
            got = getattr(cls(), f.name)
            assert (list(want) if isinstance(want, tuple) else want) == got, f.name
    refit = dataclasses.asdict(ValveExperimentConfig().fit.nn_refit)
    assert {k: refit[k] for k in fits.NN_REFIT_SETTINGS} == fits.NN_REFIT_SETTINGS
    # The default fits pass nothing over the constants: the NN cache keys stay the same.
    config = ValveExperimentConfig()
    assert fit_overrides(config.fit.nn, NNFitConfig()) == {}
    assert fit_overrides(config.fit.iterative, IterativeFitConfig()) == {}


def test_every_option_of_the_valve_command_sets_a_config_path():
    parser = argparse.ArgumentParser()
    valve_command.add_arguments(parser)
    dests = {a.dest for a in parser._actions if a.option_strings} - {"help"}
    assert dests - set(OPTIONS) == {"config", "print_config", "from_manifest", "no_limits"}
    paths = leaf_paths(ValveExperimentConfig)
    for dest, option in OPTIONS.items():
        assert option.flag in {s for a in parser._actions for s in a.option_strings}, dest
        assert all(p in paths for p in option.paths), dest
    assert parser.parse_args([]) == argparse.Namespace(
        config=None, print_config=False, from_manifest=None, no_limits=False
    )  # an option not given leaves the config as it is
    assert flag_of("link.channel.delay_s") == "--delay-ms"
    assert flag_of("link.channel.outages[1]") == "--outage"
    assert flag_of("link.safety.max_speed") is None


def test_print_config_round_trips(capsys, tmp_path):
    text = _print_config(capsys)
    config = load_config(text, "stdout")
    assert config == ValveExperimentConfig() and dump_config(config) == text
    argv = ["--method", "nn", "--delay-ms", "30", "--outage", "2:0.5", "--valves", "1"]
    argv += ["--perception-scale", "1.5", "--no-cache", "--local-robot", "arm6"]
    text = _print_config(capsys, *argv)
    config = load_config(text, "stdout")
    assert dump_config(config) == text
    assert config.methods == ["nn"] and config.scene.valves == 1
    assert config.link.channel.delay_s == 30 * 1e-3  # as the option computed it
    assert [(o.start_s, o.duration_s) for o in config.link.channel.outages] == [(2.0, 0.5)]
    assert config.operator.camera.error_scale == 1.5 and not config.output.use_cache
    assert config.robots.local == "arm6"
    # The printed config, run back through --config, prints the same.
    path = tmp_path / "c.yaml"
    path.write_text(text)
    assert _print_config(capsys, "--config", str(path)) == text


def test_options_override_only_the_fields_they_set(capsys, tmp_path):
    config = ValveExperimentConfig(methods=["nn"], trials=5)
    config.link.channel.delay_s = 0.1
    config.fit.iterative.mu = 0.4
    path = tmp_path / "c.yaml"
    path.write_text(dump_config(config))
    got = load_config(_print_config(capsys, "--config", str(path), "--method", "direct"), "x")
    assert got.methods == ["direct"]
    assert (got.trials, got.link.channel.delay_s, got.fit.iterative.mu) == (5, 0.1, 0.4)
    # A partial file: the fields it leaves out keep their defaults.
    path.write_text("run:\n  reference_rate_hz: 250\n")
    got = load_config(_print_config(capsys, "--config", str(path)), "x")
    assert got == dataclasses.replace(
        ValveExperimentConfig(), run=dataclasses.replace(got.run, reference_rate_hz=250.0)
    )
    assert apply_options(config, {}) == config and apply_options(config, {}) is not config


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        (
            "fit:\n  iterative:\n    muu: 0.4\n",
            "fit.iterative.muu: unknown field; nearest: fit.iterative.mu",
        ),
        ("link:\n  chanel: {}\n", "link.chanel: unknown field; nearest: link.channel"),
        ("scene:\n  valves: 1.5\n", "scene.valves: must be an integer, got 1.5"),
        ("run:\n  reference_rate_hz: fast\n", "run.reference_rate_hz: must be a number"),
        ("link:\n  channel:\n    loss: .nan\n", "link.channel.loss: must be a finite number"),
        ("methods: iterative\n", "methods: must be a list (a string each)"),
        ("link:\n  channel:\n    outages: [{start: 1}]\n", "outages[0].start: unknown field"),
        ("[1, 2]\n", "must be a mapping of ValveExperimentConfig's fields"),
        ("run: [x\n", "is not a valid valve experiment config: line 2, column 1"),
        (
            "trials: 1\nseed: 2\ntrials: 3\n",
            "key 'trials' appears twice in one mapping (lines 1 and 3)",
        ),
        ("run:\n\treference_rate_hz: 10\n", "line 2, column 1: a tab character"),
    ],
)
def test_a_bad_config_file_is_a_one_line_error_naming_the_path(text, fragment, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(text, str(path))
    assert fragment in str(e.value) and "\n" not in str(e.value)
    capsys.readouterr()
    assert cli.main(["valve", "--config", str(path), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and str(path) in err and len(err.splitlines()) == 1
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("run.reference_rate_hz", 0.0, "run.reference_rate_hz: must be a positive number"),
        ("run.reference_rate_hz", 300.0, "(--reference-rate-hz)"),
        ("run.eval_latency", "soon", "run.eval_latency: must be none, measured"),
        ("run.contact_approximation", "pgs", "run.contact_approximation: must be one of"),
        (
            "operator.kind",
            "robot",
            "operator.kind: must be one of ideal, camera, got 'robot' (--operator)",
        ),
        ("operator.camera.error_scale", -1.0, "operator.camera.error_scale: must be finite"),
        ("operator.camera.max_retries", -1, "operator.camera.max_retries: must be an integer"),
        ("operator.script.turn_steps", 0, "operator.script.turn_steps: must be an integer >= 1"),
        ("fit.iterative.mu", 1.0, "fit.iterative.mu: must be < 1.0"),
        ("fit.nn_refit.learning_rate", 0.0, "fit.nn_refit.learning_rate: must be > 0.0"),
        ("link.channel.jitter_s", -1.0, "link.channel.jitter_s: must be a finite number >= 0"),
        ("link.feedback.round_trip_threshold_s", 0.0, "link.feedback.round_trip_threshold_s"),
        ("link.safety.max_speed", 0.0, "link.safety.max_speed: must be > 0"),
        ("interfaces.local.kind", "usb", "interfaces.local.kind: must be one of"),
        ("interfaces.remote.period", -1.0, "interfaces.remote.period: must be a positive"),
        ("trials", 0, "trials: must be an integer >= 1, got 0 (--trials)"),
        ("methods", [], "methods: must be a non-empty list"),
        ("methods", ["nn", "nn"], "methods: lists a method twice"),
    ],
)
def test_config_errors_name_the_path_and_the_option(path, value, message):
    config = ValveExperimentConfig()
    set_path(config, path, value)
    assert get_path(config, path) == value
    with pytest.raises(ConfigError) as e:
        validate_config(config)
    assert str(e.value).startswith(path.split(".")[0]) and message in str(e.value)


def test_set_path_checks_the_path_and_the_type():
    config = ValveExperimentConfig()
    with pytest.raises(ConfigError, match="nearest: link.channel.delay_s"):
        set_path(config, "link.channel.delay_ms", 1.0)
    with pytest.raises(ConfigError, match="is a section"):
        set_path(config, "link.channel", 1.0)
    with pytest.raises(ConfigError, match="run.parallel_sides: must be true or false"):
        set_path(config, "run.parallel_sides", 1)
    set_path(config, "run.reference_rate_hz", 250)  # an integer where a number goes
    assert config.run.reference_rate_hz == 250.0 and type(config.run.reference_rate_hz) is float
    set_path(config, "link.channel.outages", [{"start_s": 1, "duration_s": 2}])
    assert config.link.channel.outages[0].duration_s == 2.0


def _manifest(tmp_path, config: ValveExperimentConfig, **extra) -> str:
    scene = valve_scene.load_scene(config.scene.name)
    trials = sample_trials(config.trials, config.seed)
    data = {
        "format": MANIFEST_FORMAT,
        "command": "valve",
        "options": {},
        "config": {
            "experiment_yaml": dump_config(config),
            "scene_yaml": yaml_dump_typed(scene),
            "trials": [dataclasses.asdict(t) for t in trials],
            **extra,
        },
    }
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(data))
    return str(path)


def test_from_manifest_reads_the_recorded_config_back(tmp_path, capsys):
    config = ValveExperimentConfig(methods=["iterative"], trials=3, seed=4)
    config.link.channel.loss = 0.05
    config.fit.iterative.mu = 0.5
    config.run.parallel_sides = True
    config.output.out = "somewhere/else"
    config.output.use_cache = False
    manifest = _manifest(tmp_path, config)
    text = _print_config(capsys, "--from-manifest", manifest, "--no-plots", "--seed", "9")
    got = load_config(text, "x")
    # The recorded experiment; where it writes, its plots and parallel sides are this
    # command line's (the other options given are not the rerun's).
    want = dataclasses.replace(config, seed=4)
    want.output = dataclasses.replace(config.output, out="", plots=False)
    want.run = dataclasses.replace(config.run, parallel_sides=None)  # auto
    assert got == want


def test_an_old_manifest_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / "old.json"
    path.write_text(
        json.dumps(
            {
                "format": MANIFEST_FORMAT,
                "command": "valve",
                "options": {"method": "direct"},
                "config": {"scene_yaml": "{}", "trials": []},
            }
        )
    )
    capsys.readouterr()
    assert cli.main(["valve", "--from-manifest", str(path), "--print-config"]) == 2
    err = capsys.readouterr().err.strip()
    assert "older drake-teleop valve" in err and len(err.splitlines()) == 1
