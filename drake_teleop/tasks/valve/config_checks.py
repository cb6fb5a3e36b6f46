"""The checks of a whole :class:`~.experiment_config.ValveExperimentConfig` that need no
scene and start nothing: :func:`validate_config`.

Every error is one :class:`~drake_teleop.common.errors.ConfigError` line that names the
config path and, where an option sets it, the option: ``run.reference_rate_hz: must be a
positive number, got 0.0 (--reference-rate-hz)``. What needs the scene or the robots
loaded (the valve count, each robot's gripper and workspace) is checked by
:func:`~drake_teleop.tasks.valve.experiment.load_experiment`.
"""

from __future__ import annotations

import dataclasses
import math
import re

from drake_teleop.common.errors import ConfigError
from drake_teleop.link.link_config import FEEDBACK_MODES
from drake_teleop.recording.recording_config import check_record_config
from drake_teleop.tasks.valve.experiment_config import (
    ValveExperimentConfig,
    flag_of,
)
from drake_teleop.tasks.valve.fits import METHODS
from drake_teleop.tasks.valve.run_options import (
    CONTACT_APPROXIMATIONS,
    OPERATORS,
    check_reference_rate,
    parse_eval_latency,
)

__all__ = ["FIT_RANGES", "config_error", "validate_config"]

#: Ranges of the fit settings (lower, upper, lower open?, upper open?); ``None`` is
#: unbounded. A fit setting absent here takes any finite value of its type.
FIT_RANGES = {
    "mu": (0.0, 1.0, True, True),
    "beta_position": (0.0, 1.0, True, False),
    "beta_orientation": (0.0, 1.0, True, False),
    "position_tolerance": (0.0, None, True, True),
    "orientation_tolerance": (0.0, None, True, True),
    "max_kernels": (1, None, False, True),
    "patience": (1, None, False, True),
    "coupling_layers": (1, None, False, True),
    "hidden_units": (1, None, False, True),
    "jacobian_samples": (1, None, False, True),
    "max_seconds": (0.0, None, True, True),
    "max_steps": (1, None, False, True),
    "coupling_hidden_layers": (1, None, False, True),
    "orientation_hidden_layers": (1, None, False, True),
    "orientation_units": (1, None, False, True),
    "scale_bound": (0.0, None, True, True),
    "learning_rate": (0.0, None, True, True),
}


def config_error(path: str, message: str) -> ConfigError:
    """``"<path>: <message> (<flag>)"``, the flag where an option sets ``path``."""
    flag = flag_of(path)
    return ConfigError(f"{path}: {message}" + (f" ({flag})" if flag else ""))


def _reword(path: str, error: Exception, *names: str) -> ConfigError:
    """An existing validator's message, its leading field or option name replaced by
    ``path``."""
    msg = str(error)
    for name in names:
        if msg.startswith(name):
            msg = msg[len(name) :].lstrip(" :")
            break
    return config_error(path, msg)


def _number(path: str, v, *, low=None, low_open=False) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise config_error(path, f"must be a finite number, got {v!r}")
    if low is not None and (v < low or (low_open and v == low)):
        raise config_error(path, f"must be finite and {'>' if low_open else '>='} {low}, got {v!r}")


def _integer(path: str, v, low: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise config_error(path, f"must be an integer >= {low}, got {v!r}")


def _choice(path: str, v, choices) -> None:
    if v not in choices:
        raise config_error(path, f"must be one of {', '.join(choices)}, got {v!r}")


def check_fit_value(path: str, name: str, v) -> None:
    """One fit setting against its type's range (:data:`FIT_RANGES`)."""
    if isinstance(v, bool) or v is None:
        return
    if isinstance(v, list):
        if len(v) != 3 or not all(math.isfinite(x) and x >= 0 for x in v):
            raise config_error(path, f"must be a list of 3 finite numbers >= 0, got {v!r}")
        return
    if not math.isfinite(v):
        raise config_error(path, f"must be finite, got {v!r}")
    lo, hi, lo_open, hi_open = FIT_RANGES.get(name, (None, None, True, True))
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise config_error(path, f"must be {'>' if lo_open else '>='} {lo}, got {v!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise config_error(path, f"must be {'<' if hi_open else '<='} {hi}, got {v!r}")


def validate_config(config: ValveExperimentConfig) -> None:
    """Check the whole tree; nothing is loaded or started.

    Raises:
        ConfigError: the first bad field, one line naming its path (and its option).
    """
    if not config.methods:
        raise config_error("methods", f"must be a non-empty list of {list(METHODS)}")
    for m in config.methods:
        _choice("methods", m, METHODS)
    if len(set(config.methods)) != len(config.methods):
        raise config_error("methods", f"lists a method twice: {config.methods}")
    _integer("trials", config.trials, 1)
    _integer("seed", config.seed, 0)
    if not config.scene.name:
        raise config_error("scene.name", "must name a shipped scene or a scene YAML file")
    if config.scene.valves is not None:
        _integer("scene.valves", config.scene.valves, 1)
    for side in ("local", "remote"):
        if not getattr(config.robots, side):
            raise config_error(f"robots.{side}", "must name a shipped robot or a robot file")
    _check_run(config)
    _check_operator(config)
    for section in ("iterative", "nn", "iterative_refit", "nn_refit"):
        settings = getattr(config.fit, section)
        for f in dataclasses.fields(settings):
            check_fit_value(f"fit.{section}.{f.name}", f.name, getattr(settings, f.name))
    _check_link(config)
    _check_interfaces(config)
    for name, problem in check_record_config(config.record):
        raise config_error(f"record.{name}", problem)
    if config.record.active and config.run.parallel_sides:
        raise config_error(
            "record.enabled", "not with --parallel-sides (the recorder reads both sides)"
        )
    if config.record.active and config.interfaces.any_lcm:
        raise config_error(
            "record.enabled", "not with robots over LCM (it records simulated robots only)"
        )


def _check_run(config: ValveExperimentConfig) -> None:
    run = config.run
    try:
        check_reference_rate(run.reference_rate_hz)
    except ValueError as e:
        raise _reword("run.reference_rate_hz", e, "--reference-rate-hz") from None
    try:
        parse_eval_latency(run.eval_latency)
    except ValueError as e:
        raise _reword("run.eval_latency", e, "--eval-latency") from None
    _choice("run.contact_approximation", run.contact_approximation, CONTACT_APPROXIMATIONS)
    for name in ("local_joint_damping", "local_posture_stiffness"):
        _number(f"run.{name}", getattr(run, name), low=0.0)


def _check_operator(config: ValveExperimentConfig) -> None:
    op = config.operator
    _choice("operator.kind", op.kind, OPERATORS)
    try:
        op.camera.validate()
    except ValueError as e:
        m = re.match(r"camera operator (\w+) (.*)", str(e))
        if m is None:
            raise config_error("operator.camera", str(e)) from None
        raise config_error(f"operator.camera.{m.group(1)}", m.group(2)) from None
    script = op.script
    for f in dataclasses.fields(script):
        v = getattr(script, f.name)
        if f.name == "turn_steps":
            _integer("operator.script.turn_steps", v, 1)
        else:
            _number(f"operator.script.{f.name}", v, low=0.0, low_open=f.name != "settle_s")


def _check_link(config: ValveExperimentConfig) -> None:
    ch = config.link.channel
    for name in ("delay_s", "jitter_s"):
        v = getattr(ch, name)
        if not math.isfinite(v) or v < 0:
            raise config_error(f"link.channel.{name}", f"must be a finite number >= 0, got {v!r}")
    if not math.isfinite(ch.loss) or not 0.0 <= ch.loss < 1.0:
        raise config_error("link.channel.loss", f"must be in [0, 1), got {ch.loss!r}")
    if not math.isfinite(ch.burst_length) or ch.burst_length < 1.0:
        raise config_error("link.channel.burst_length", f"must be >= 1, got {ch.burst_length!r}")
    for i, o in enumerate(ch.outages):
        if not (math.isfinite(o.start_s) and math.isfinite(o.duration_s)) or (
            min(o.start_s, o.duration_s) < 0
        ):
            raise config_error(
                f"link.channel.outages[{i}]", f"needs start_s, duration_s >= 0, got {o}"
            )
    _integer("link.channel.seed", ch.seed, 0)
    for name, sub in (("channel", ch), ("feedback", config.link.feedback)):
        if name == "feedback":
            _choice("link.feedback.mode", sub.mode, FEEDBACK_MODES)
        try:
            sub.validate()  # e.g. a loss rate too high for its bursts
        except ValueError as e:
            raise _link_error(e) from None
    try:
        config.link.safety.validate()
    except ValueError as e:
        raise _link_error(e) from None


def _link_error(e: ValueError) -> ConfigError:
    m = re.match(r"(channel|feedback|safety)\.(\w+) (.*)", str(e))
    if m is None:
        return ConfigError(f"link: {e}")
    path = f"link.{m.group(1)}.{m.group(2)}"
    if path == "link.channel.loss":  # the loss rate's clash with the bursts
        return ConfigError(f"{path}: {m.group(3)} (--loss, --burst)")
    return config_error(path, m.group(3))


def _check_interfaces(config: ValveExperimentConfig) -> None:
    ifs = config.interfaces
    for side in ("local", "remote"):
        path = f"interfaces.{side}"
        try:
            getattr(ifs, side).validate(path)
        except ValueError as e:
            m = re.match(rf"{re.escape(path)}(\.\w+)?:? (.*)", str(e))
            sub = path + (m.group(1) or "") if m else path
            raise config_error(sub, m.group(2) if m else str(e)) from None
    lcm = [s for s in ("local", "remote") if getattr(ifs, s).is_lcm]
    if ifs.fake_driver and not lcm:
        raise config_error(
            "interfaces.fake_driver", "needs a side over LCM (--local lcm or --remote lcm)"
        )
    if lcm and not ifs.fake_driver:
        raise config_error(
            f"interfaces.{lcm[0]}.kind",
            "valve on a robot over LCM needs --fake-driver: a real valve's angle is not "
            "measured here (use `drake-teleop bilateral` with real robots)",
        )
    for side in lcm:
        if getattr(ifs, side).lcm_url:
            raise config_error(
                f"interfaces.{side}.lcm_url",
                "a fake driver runs in this process on an in-process LCM; lcm_url is for a "
                "driver elsewhere (drop one of them)",
            )
    if config.operator.kind == "camera" and lcm:
        raise config_error(
            "operator.kind", "camera drives a simulated operator; not with robots over LCM"
        )
    if config.run.parallel_sides and (config.operator.kind == "camera" or lcm):
        raise config_error(
            "run.parallel_sides",
            "needs simulated robots and the ideal operator (the camera operator and robots "
            "over LCM read both sides at every step)",
        )
