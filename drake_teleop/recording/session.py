"""A run's recording: one LeRobot dataset, one episode per trial.

:class:`Recording` makes each trial's :class:`~.recorder.RecordingExtension` (the
recorder and cameras the bilateral builder adds), opens the dataset at the trial's first
frame (its features are the built diagram's), and saves or drops the episode when the
trial ends. :func:`MakeRecording` opens one from a :class:`RecordConfig`.
"""

from __future__ import annotations

import copy
from pathlib import Path

from drake_teleop.recording.dataset import (
    EpisodeWriter,
    check_append,
    check_lerobot,
    check_new_folder,
    open_dataset,
)
from drake_teleop.recording.recorder import RecordingExtension
from drake_teleop.recording.recording_config import RecordConfig

__all__ = ["MakeRecording", "Recording", "check_recording", "record_target"]


class Recording:
    """One dataset that a run's trials record into, in order.

    Args:
        config: rate and cameras.
        root: the dataset folder (new, empty, or a dataset with the same features).
        option: the option that named ``root``, for the messages.
        robot_type: stamped in a new dataset (``panda/panda``: local/remote).
        features: the features the run's diagrams are expected to give (checked against
            an existing dataset before the run; each trial's are checked against them);
            ``None``: the first trial's.

    Attributes:
        writer: the :class:`EpisodeWriter`, once the first frame came.
        features: the dataset's features.
    """

    def __init__(
        self,
        config: RecordConfig,
        root: Path,
        *,
        option: str,
        robot_type: str,
        features: dict | None = None,
    ):
        self.config = config
        self.root = Path(root)
        self.option = option
        self.robot_type = robot_type
        self.writer: EpisodeWriter | None = None
        self.features: dict | None = features
        self._extension: RecordingExtension | None = None
        self._task = ""
        self._in_episode = False

    def extension(self, task: str, **kwargs) -> RecordingExtension:
        """The next trial's extension (for ``MakeBilateralTeleopDiagram``'s
        ``extensions``); its frames carry ``task``. ``kwargs``: the extension's
        ``joint_names``, ``look_at``, ``wrist_frame``, ``external``."""
        self._task = task
        self._extension = RecordingExtension(self.config, self._add, **kwargs)
        return self._extension

    def begin(self) -> None:
        """Opens the dataset and begins the episode now, rather than at its first frame
        (once the extension's diagram is built): a run paced to real time would otherwise
        stall at its first frame while lerobot is imported and the dataset opened."""
        if not self._in_episode:
            self._begin()
            self._in_episode = True

    def _add(self, t: float, frame: dict) -> None:
        if not self._in_episode:
            self._begin()
            self._in_episode = True
        self.writer.add(t, frame)

    def _begin(self) -> None:
        features = self._extension.layout.features()
        if self.features is not None and features != self.features:
            # The expected features are derived from the config; a diagram that logs
            # otherwise is a bug, not bad input.
            differ = sorted(
                k
                for k in set(features) | set(self.features)
                if features.get(k) != self.features.get(k)
            )
            raise RuntimeError(
                f"the trial's recorded features differ from the expected ones: {differ}"
            )
        if self.writer is None:
            fps = int(round(self.config.rate_hz))
            # A copy: LeRobot adds its video settings to the dict it is given.
            dataset = open_dataset(
                self.root,
                copy.deepcopy(features),
                fps,
                robot_type=self.robot_type,
                option=self.option,
            )
            self.writer = EpisodeWriter(dataset)
            self.features = features
        self.writer.start(self._task)

    def end(self, metadata: dict, *, keep: bool, mapping=None) -> int | None:
        """Ends the trial's episode: saved with ``metadata`` (and ``mapping`` beside it)
        when ``keep``, else dropped; returns its index (``None``: dropped or no frame)."""
        if not self._in_episode:
            return None
        self._in_episode = False
        if not keep:
            self.writer.discard()
            return None
        return self.writer.save(metadata, mapping)

    def discard(self) -> None:
        """Drops the frames of the trial under way (it raised)."""
        if self._in_episode:
            self.writer.discard()
            self._in_episode = False

    def close(self) -> None:
        """Finalizes the dataset (the saved episodes load back); safe to call twice."""
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def MakeRecording(
    config: RecordConfig, run_dir: Path, *, robot_type: str, features: dict | None = None
) -> Recording:
    """The recording a run's ``record`` section asks for: into ``record.to`` or
    ``<run_dir>/dataset``."""
    root, option = record_target(config, run_dir)
    return Recording(config, root, option=option, robot_type=robot_type, features=features)


def record_target(config: RecordConfig, run_dir) -> tuple[Path | None, str]:
    """Where a run's recording goes and the option that says so: ``record.to``
    (``--record-to``), else ``<run_dir>/dataset`` (``--record``; ``None`` while the run
    folder is not known)."""
    if config.to:
        return Path(config.to), "--record-to"
    return (None if run_dir is None else Path(run_dir) / "dataset"), "--record"


def check_recording(config: RecordConfig, features: dict, run_dir=None) -> None:
    """Refuses, in one line and before anything is fitted or written, a recording that
    cannot be made: no lerobot package, a target folder that is neither new, empty nor a
    dataset, or a dataset whose features or rate differ from this run's.

    Args:
        features: the run's features (a task's ``expected_features``).
        run_dir: the run folder, when known (its ``dataset/`` is the target without
            ``record.to``).
    """
    if not config.active:
        return
    check_lerobot()
    root, option = record_target(config, run_dir)
    if root is None:
        return
    check_new_folder(root, option=option)
    if (root / "meta" / "info.json").is_file():
        check_append(root, features, int(round(config.rate_hz)), option=option)
