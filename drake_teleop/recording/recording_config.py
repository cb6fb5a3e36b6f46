"""The ``record`` section of a run's config: whether and how a run is recorded as a
LeRobot dataset.

A typed dataclass, loadable with ``pydrake.common.yaml.yaml_load_typed``; free of heavy
imports (lerobot is imported only when a dataset is opened, :mod:`.dataset`).
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
import math
from dataclasses import dataclass

__all__ = ["CAMERA_CHOICES", "RecordConfig", "check_record_config"]

#: ``cameras`` choices: none; a scene camera per side; those and a wrist camera on the
#: remote hand.
CAMERA_CHOICES = ("none", "scene", "all")


@dataclass
class RecordConfig:
    """How a run is recorded (``drake-teleop valve --record``).

    Attributes:
        enabled: write a LeRobot dataset, one episode per trial (``--record``).
        to: record into the dataset in this folder instead of ``dataset/`` in the run
            folder (``--record-to DIR``, which records without ``--record``); a new folder
            is created, an existing dataset is appended to only when its features and rate
            match.
        rate_hz: frames per simulated second (``--record-rate-hz``); each frame is
            sampled by a periodic publish event at ``k / rate_hz`` s of simulated time.
        cameras: ``none`` (states and actions only, the default: rendering costs
            more than the simulation), ``scene`` (a scene camera per side) or ``all``
            (and a wrist camera on the remote hand) (``--cameras``).
        width, height: each camera's image size (pixels).
        fov_y_deg: each camera's vertical field of view (degrees).
    """

    enabled: bool = False
    to: str = ""
    rate_hz: float = 30.0
    cameras: str = "none"
    width: int = 320
    height: int = 240
    fov_y_deg: float = 60.0

    @property
    def active(self) -> bool:
        """Whether the run is recorded (``enabled`` or a ``to`` folder)."""
        return self.enabled or bool(self.to)

    @property
    def camera_names(self) -> tuple[str, ...]:
        """The cameras ``cameras`` asks for, in the dataset's order."""
        if self.cameras == "none":
            return ()
        scene = ("local_scene", "remote_scene")
        return scene if self.cameras == "scene" else (*scene, "remote_wrist")


def check_record_config(config: RecordConfig) -> list[tuple[str, str]]:
    """``[(field, problem)]`` of a record section (empty: valid)."""
    problems = []
    if config.cameras not in CAMERA_CHOICES:
        problems.append(
            ("cameras", f"must be one of {', '.join(CAMERA_CHOICES)}, got {config.cameras!r}")
        )
    rate = config.rate_hz
    if not (isinstance(rate, int | float) and math.isfinite(rate) and 0 < rate <= 1000):
        problems.append(("rate_hz", f"must be in (0, 1000] frames per second, got {rate!r}"))
    elif abs(rate - round(rate)) > 1e-9:
        # LeRobot stores fps as an integer and stamps frames k / fps.
        problems.append(("rate_hz", f"must be a whole number of frames per second, got {rate!r}"))
    for name in ("width", "height"):
        value = getattr(config, name)
        if not 16 <= value <= 4096:
            problems.append((name, f"must be in 16..4096 pixels, got {value}"))
    if not 1.0 <= config.fov_y_deg <= 170.0:
        problems.append(("fov_y_deg", f"must be in [1, 170] degrees, got {config.fov_y_deg}"))
    return problems
