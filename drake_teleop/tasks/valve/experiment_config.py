"""The valve experiment's config: one dataclass tree holding everything a run needs.

:class:`ValveExperimentConfig` is loadable and dumpable with Drake's ``yaml_load_typed``
/ ``yaml_dump_typed`` (:func:`load_config`, :func:`dump_config`); its defaults are
``drake-teleop valve``'s. ``drake-teleop valve`` maps its options onto it
(:data:`OPTIONS`), ``--print-config`` prints it, ``--config FILE`` reads it, the run's
``manifest.json`` stores it, and ``drake-teleop sweep`` varies it by path
(``fit.iterative.mu``, ``link.channel.delay_s``, ``operator.kind``).
:func:`~drake_teleop.tasks.valve.config_checks.validate_config` checks all of it before
anything runs.

The tree (config paths)::

    scene        name, valves
    robots       local, remote
    methods, trials, seed
    fit          iterative, nn, iterative_refit, nn_refit
    operator     kind, camera (CameraOperatorParams), script (TaskScriptConfig)
    run          RunConfig: reference rate, eval latency, contact solver, local damping...
    link         channel, feedback, safety (the link layer's configs)
    interfaces   local, remote (InterfaceConfig), fake_driver
    output       out, force, plots, meshcat, use_cache
    record       RecordConfig: enabled, to, rate_hz, cameras, width, height (a LeRobot dataset)
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
import copy
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import (
    yaml_dump_typed,
    yaml_load_typed,
)

from drake_teleop.common.config_io import load_yaml_data, one_line, read_yaml_text
from drake_teleop.common.config_paths import (
    set_path,
    walk_data,
)
from drake_teleop.common.errors import ConfigError
from drake_teleop.hardware.interface_config import InterfaceConfig
from drake_teleop.link.link_config import (
    ChannelConfig,
    FeedbackConfig,
    OutageConfig,
    SafetyConfig,
)
from drake_teleop.operators.camera_config import CameraOperatorParams
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.tasks.valve.fits import METHODS
from drake_teleop.tasks.valve.run_options import RunConfig
from drake_teleop.tasks.valve.script import TaskScriptConfig

__all__ = [
    "OPTIONS",
    "FitConfig",
    "InterfacesConfig",
    "IterativeFitConfig",
    "LinkConfig",
    "NNFitConfig",
    "Option",
    "OperatorConfig",
    "OutputConfig",
    "RobotsConfig",
    "SceneChoiceConfig",
    "ValveExperimentConfig",
    "apply_options",
    "dump_config",
    "fit_overrides",
    "flag_of",
    "load_config",
    "load_config_file",
]


@dataclass
class SceneChoiceConfig:
    """Which scene, and how much of it.

    Attributes:
        name: a shipped scene's name (``default``, ``large``, ``viapoint``, ``moving``,
            ``moving_local``) or a scene YAML file.
        valves: turn only the first ``valves`` valves (``None``: all).
    """

    name: str = "default"
    valves: int | None = None


@dataclass
class RobotsConfig:
    """Each side's robot: a shipped robot's name (``drake-teleop robots``) or a robot
    YAML file."""

    local: str = "panda"
    remote: str = "panda"


@dataclass
class IterativeFitConfig:
    """``IterativeMapping.fit``'s settings (the paper's; ``N_s = 1``).

    The defaults are ``fits.ITERATIVE_SETTINGS`` over the fit's own defaults.
    """

    mu: float = 0.6
    beta_position: float = 0.95
    beta_orientation: float = 0.9
    position_tolerance: float = 1e-3
    orientation_tolerance: float = 0.025
    max_kernels: int = 20000
    patience: int = 1000


@dataclass
class NNFitConfig:
    """``FlowMapping.fit``'s settings (the NN method, a Real NVP flow).

    The defaults are ``fits.NN_SETTINGS`` over the fit's own defaults. ``max_steps``
    ``None`` trains until converged or ``max_seconds``.
    """

    coupling_layers: int = 4
    hidden_units: int = 24
    lambdas: list[float] = field(default_factory=lambda: [0.002, 0.01, 0.3])
    jacobian_samples: int = 200
    position_tolerance: float = 1e-3
    orientation_tolerance: float = 0.025
    max_seconds: float = 120.0
    max_steps: int | None = None
    seed: int = 0
    coupling_hidden_layers: int = 2
    orientation_hidden_layers: int = 4
    orientation_units: int = 24
    scale_bound: float = 2.0
    learning_rate: float = 0.01
    polish: bool = True


@dataclass
class FitConfig:
    """The mappings' fit settings.

    Attributes:
        iterative: the iterative method's fit.
        nn: the NN method's training.
        iterative_refit: the online re-fit of the iterative mapping (scenes whose blocks
            move), from scratch.
        nn_refit: the online NN fine-tune from the previous mapping's weights: half the
            fresh fit's learning rate (``fits.NN_REFIT_SETTINGS``).
    """

    iterative: IterativeFitConfig = field(default_factory=IterativeFitConfig)
    nn: NNFitConfig = field(default_factory=NNFitConfig)
    iterative_refit: IterativeFitConfig = field(default_factory=IterativeFitConfig)
    nn_refit: NNFitConfig = field(default_factory=lambda: NNFitConfig(learning_rate=5e-3))


@dataclass
class OperatorConfig:
    """Who drives the local robot.

    Attributes:
        kind: ``"ideal"`` (the scripted operator who knows its targets) or ``"camera"``
            (one who aims by noisy looks; the remote side through a 150 ms video for
            the direct baseline).
        camera: the camera operator's perception and behaviour (``error_scale`` is
            ``--perception-scale``).
        script: the scripted plan's timings and tolerances (both kinds).
    """

    kind: str = "ideal"
    camera: CameraOperatorParams = field(default_factory=CameraOperatorParams)
    script: TaskScriptConfig = field(default_factory=TaskScriptConfig)


@dataclass
class LinkConfig:
    """The link between the two sides (:mod:`drake_teleop.link.link_config`): the
    network, the delay-aware feedback and the safety layer."""

    channel: ChannelConfig = field(default_factory=ChannelConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)


@dataclass
class InterfacesConfig:
    """How each side reaches its robot: simulated, or over LCM.

    Attributes:
        local, remote: each side's interface (``kind`` ``sim`` or ``lcm``).
        fake_driver: simulate every LCM side's Panda driver in this process, each on its
            own in-process LCM (a valve run over LCM needs it: a real valve's angle is not
            measured here).
    """

    local: InterfaceConfig = field(default_factory=InterfaceConfig)
    remote: InterfaceConfig = field(default_factory=InterfaceConfig)
    fake_driver: bool = False

    @property
    def any_lcm(self) -> bool:
        return self.local.is_lcm or self.remote.is_lcm


@dataclass
class OutputConfig:
    """What a run writes, and where.

    Attributes:
        out: the output folder (empty: a fresh folder under ``runs/``).
        force: allow writing into an existing non-empty folder.
        plots: write the PNG figures.
        meshcat: show both worlds live in Meshcat and save an HTML replay.
        use_cache: read and write the NN mapping cache.
    """

    out: str = ""
    force: bool = False
    plots: bool = True
    meshcat: bool = False
    use_cache: bool = True


@dataclass
class ValveExperimentConfig:
    """Everything a valve run needs (``drake-teleop valve --print-config`` shows it).

    Attributes:
        scene: the scene and how many of its valves to turn.
        robots: each side's robot.
        methods: the mappings to compare, a non-empty subset of ``fits.METHODS``.
        trials: trials per method; each draws valve-pose, operator and friction
            variations from ``seed``.
        seed: the seed of the trials.
        fit: the mappings' fit settings.
        operator: who drives the local robot.
        run: how the trials are simulated.
        link: network, feedback and safety.
        interfaces: simulated robots or robots over LCM.
        output: the output folder and what goes in it.
        record: whether the run is recorded as a LeRobot dataset, at what rate and with
            which cameras.
    """

    scene: SceneChoiceConfig = field(default_factory=SceneChoiceConfig)
    robots: RobotsConfig = field(default_factory=RobotsConfig)
    methods: list[str] = field(default_factory=lambda: list(METHODS))
    trials: int = 2
    seed: int = 0
    fit: FitConfig = field(default_factory=FitConfig)
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    run: RunConfig = field(default_factory=RunConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    interfaces: InterfacesConfig = field(default_factory=InterfacesConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    record: RecordConfig = field(default_factory=RecordConfig)


def dump_config(config: ValveExperimentConfig) -> str:
    """The config as YAML (every field; every float exactly)."""
    return yaml_dump_typed(config)


def load_config(text: str, where: str) -> ValveExperimentConfig:
    """A config from YAML text (fields left out keep their defaults).

    Args:
        text: the YAML.
        where: what it came from (a file name), for the messages.

    Raises:
        ConfigError: not YAML, an unknown field (with the nearest valid paths), a wrong
            type or a non-finite number: one line naming ``where`` and the field's path.
    """
    # Syntax (with the line) and duplicate keys (with both lines).
    raw = load_yaml_data(text, where, what="valve experiment config")
    try:
        walk_data(ValveExperimentConfig, {} if raw is None else raw)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    try:
        return yaml_load_typed(schema=ValveExperimentConfig, data=text or "{}")
    except Exception as e:  # Drake's loader: whatever the walk above let through
        raise ConfigError(
            f"{where} is not a valid valve experiment config: {one_line(e)}"
        ) from None


def load_config_file(path) -> ValveExperimentConfig:
    """:func:`load_config` of a file (``--config``)."""
    path = Path(path)
    text = read_yaml_text(path, what="valve experiment config")
    return load_config(text, str(path))


def fit_overrides(settings, defaults) -> dict:
    """The fields of a fit config that differ from ``defaults`` (another of its type), as
    the keyword arguments ``fits.fit_mapping`` lays over its fixed settings.

    Passing only what differs keeps the NN cache key of an unchanged fit the one of
    ``fits.NN_SETTINGS``.
    """
    base = dataclasses.asdict(defaults)
    return {k: v for k, v in dataclasses.asdict(settings).items() if v != base[k]}


# ----------------------------------------------------------------------------------------
# The command line's options onto the tree


def _all_methods(method: str) -> list[str]:
    return list(METHODS) if method == "all" else [method]


def _ms(value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"must be a number of milliseconds, got {value!r}")
    return value * 1e-3


def _negate(value: bool) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"must be true or false, got {value!r}")
    return not value


def _outages(texts: list[str]) -> list[OutageConfig]:
    outages = []
    for text in [texts] if isinstance(texts, str) else texts:
        try:
            start, duration = (float(x) for x in str(text).split(":"))
        except ValueError:
            raise ConfigError(f"--outage must be START_S:DURATION_S, got {text!r}") from None
        if not (math.isfinite(start) and math.isfinite(duration)) or min(start, duration) < 0:
            raise ConfigError(f"--outage needs START_S, DURATION_S >= 0, got {text!r}")
        outages.append(OutageConfig(start_s=start, duration_s=duration))
    return outages


@dataclass(frozen=True)
class Option:
    """Where a ``drake-teleop valve`` option lands in the tree.

    Attributes:
        flag: the option (``--delay-ms``).
        paths: the config paths it sets (``--lcm-url`` sets both sides').
        to_config: the option's value -> the paths' value (``None``: as it is).
    """

    flag: str
    paths: tuple[str, ...]
    to_config: Callable | None = None

    def value(self, option_value):
        return option_value if self.to_config is None else self.to_config(option_value)


#: ``--parallel-sides`` words -> ``run.parallel_sides`` (``None``: auto).
_PARALLEL_SIDES = {"auto": None, "on": True, "off": False}


#: ``{argparse dest: Option}`` of every option of ``drake-teleop valve`` that sets a part
#: of the config (the others: ``--config``, ``--print-config``, ``--from-manifest``).
OPTIONS: dict[str, Option] = {
    "method": Option("--method", ("methods",), _all_methods),
    "trials": Option("--trials", ("trials",)),
    "seed": Option("--seed", ("seed",)),
    "scene": Option("--scene", ("scene.name",)),
    "valves": Option("--valves", ("scene.valves",)),
    "out": Option("--out", ("output.out",), str),
    "force": Option("--force", ("output.force",)),
    "meshcat": Option("--meshcat", ("output.meshcat",)),
    "no_cache": Option("--no-cache", ("output.use_cache",), _negate),
    "no_plots": Option("--no-plots", ("output.plots",), _negate),
    "reference_rate_hz": Option("--reference-rate-hz", ("run.reference_rate_hz",)),
    "eval_latency": Option("--eval-latency", ("run.eval_latency",), str),
    "operator": Option("--operator", ("operator.kind",)),
    "perception_scale": Option("--perception-scale", ("operator.camera.error_scale",)),
    "local_joint_damping": Option("--local-joint-damping", ("run.local_joint_damping",)),
    "local_posture_stiffness": Option(
        "--local-posture-stiffness", ("run.local_posture_stiffness",)
    ),
    "contact_approximation": Option("--contact-approximation", ("run.contact_approximation",)),
    "parallel_sides": Option("--parallel-sides", ("run.parallel_sides",), _PARALLEL_SIDES.get),
    "local": Option("--local", ("interfaces.local.kind",)),
    "remote": Option("--remote", ("interfaces.remote.kind",)),
    "lcm_url": Option("--lcm-url", ("interfaces.local.lcm_url", "interfaces.remote.lcm_url")),
    "fake_driver": Option("--fake-driver", ("interfaces.fake_driver",)),
    "local_robot": Option("--local-robot", ("robots.local",)),
    "remote_robot": Option("--remote-robot", ("robots.remote",)),
    "delay_ms": Option("--delay-ms", ("link.channel.delay_s",), _ms),
    "jitter_ms": Option("--jitter-ms", ("link.channel.jitter_s",), _ms),
    "loss": Option("--loss", ("link.channel.loss",)),
    "burst": Option("--burst", ("link.channel.burst_length",)),
    "outage": Option("--outage", ("link.channel.outages",), _outages),
    "feedback": Option("--feedback", ("link.feedback.mode",)),
    "record": Option("--record", ("record.enabled",)),
    "record_to": Option("--record-to", ("record.to",), str),
    "record_rate_hz": Option("--record-rate-hz", ("record.rate_hz",)),
    "cameras": Option("--cameras", ("record.cameras",)),
}

_FLAGS = {path: o.flag for o in OPTIONS.values() for path in o.paths}


def flag_of(path: str) -> str | None:
    """The option that sets ``path`` (``"--delay-ms"`` for ``link.channel.delay_s``), or
    ``None``; a path inside a list (``link.channel.outages[0]``) is its list's."""
    return _FLAGS.get(path.split("[", 1)[0])


def apply_options(config: ValveExperimentConfig, options: dict) -> ValveExperimentConfig:
    """A copy of ``config`` with ``drake-teleop valve`` options laid over it.

    Args:
        config: the base (the defaults, or a ``--config`` file's).
        options: ``{argparse dest: value}`` of the options given (:data:`OPTIONS`).

    Raises:
        ConfigError: a value the option's paths cannot take (one line).
    """
    out = copy.deepcopy(config)
    for dest, value in options.items():
        option = OPTIONS[dest]
        converted = option.value(value)
        for path in option.paths:
            set_path(out, path, copy.deepcopy(converted))
    return out
