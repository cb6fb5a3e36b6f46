"""The LeRobot dataset a recording writes: opened (or created), one episode per trial,
its per-episode metadata beside it, and read back for ``drake-teleop dataset info``.

The dataset is LeRobot's own format (v3.0), written through the ``lerobot`` package
(``pip install -e ".[lerobot]"``): ``LeRobotDataset(repo_id, root=DIR)`` loads it, with no
network. LeRobot's episode table has no place for free-form metadata, so each episode's
task, method, mapping, robots, seed, success and metrics are one JSON line of
``meta/drake_teleop_episodes.jsonl`` (:data:`EPISODES_FILE`), and each episode's fitted
mapping is ``mappings/episode_<k>.npz`` beside it.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from drake_teleop.common.errors import InputError

__all__ = [
    "EPISODES_FILE",
    "INSTALL_HINT",
    "REPO_ID",
    "DatasetError",
    "EpisodeWriter",
    "check_append",
    "check_lerobot",
    "check_new_folder",
    "dataset_summary",
    "load_dataset",
    "open_dataset",
]

#: The per-episode metadata, one JSON object a line, in the dataset's ``meta/``.
EPISODES_FILE = "meta/drake_teleop_episodes.jsonl"
#: The repository id stamped in the dataset (it is never pushed from here).
REPO_ID = "local/drake_teleop"
INSTALL_HINT = 'pip install -e ".[lerobot]"'


class DatasetError(InputError):
    """A dataset folder that cannot be written to or read as asked (one line)."""


def _lerobot():
    """``lerobot.datasets.lerobot_dataset`` (imported here: it pulls torch, datasets and
    the video codecs, seconds of start-up that runs without ``--record`` never pay)."""
    # A local dataset only: a missing file must not turn into a download from the hub.
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    # The AV1 encoder's banner and notices (some 20 lines an episode) would bury the
    # run's output: its errors only.
    os.environ.setdefault("SVT_LOG", "1")
    try:
        import datasets
        from lerobot.datasets import lerobot_dataset
    except ImportError as e:
        raise DatasetError(
            f"recording needs the lerobot package ({e.name or e}); install it with {INSTALL_HINT}"
        ) from None
    # Its per-episode "Map" bars would interleave with the run's own progress bar.
    datasets.disable_progress_bars()
    return lerobot_dataset


def check_lerobot() -> None:
    """Raises :class:`DatasetError` (one line, with the install command) without lerobot.

    Cheap (no import): a command calls it before any long work.
    """
    import importlib.util

    if importlib.util.find_spec("lerobot") is None:
        raise DatasetError(f"--record needs the lerobot package; install it with {INSTALL_HINT}")


def _is_dataset(root: Path) -> bool:
    return (root / "meta" / "info.json").is_file()


def _comparable(features: dict) -> dict:
    """The user features as JSON would hold them (shapes as lists), LeRobot's own
    bookkeeping columns left out."""
    skip = {"timestamp", "frame_index", "episode_index", "index", "task_index"}
    out = {}
    for key, ft in features.items():
        if key in skip:
            continue
        out[key] = {
            "dtype": ft["dtype"],
            "shape": list(ft["shape"]),
            "names": list(ft["names"]) if ft.get("names") is not None else None,
        }
    return out


def open_dataset(root: Path, features: dict, fps: int, *, robot_type: str, option: str):
    """A ``LeRobotDataset`` to record into: created at ``root`` (which must not exist or
    be empty), or the one there to append to.

    Args:
        root: the dataset folder.
        features: the recording's features (:meth:`FeatureLayout.features`).
        fps: frames per second.
        robot_type: stamped in a new dataset's info.
        option: the option that named ``root`` (for the messages).

    Raises:
        DatasetError: ``root`` holds something that is not a dataset, or a dataset whose
            features or rate differ (one line naming the first difference).
    """
    lrd = _lerobot()
    root = Path(root)
    use_videos = any(ft["dtype"] == "video" for ft in features.values())
    if _is_dataset(root):
        check_append(root, features, fps, option=option)
        ds = lrd.LeRobotDataset(REPO_ID, root=root, video_backend="pyav")
        if use_videos:
            ds.start_image_writer(num_threads=2)
        return ds
    check_new_folder(root, option=option)
    if root.exists():
        root.rmdir()  # LeRobot creates the folder itself and refuses an existing one
    return lrd.LeRobotDataset.create(
        REPO_ID,
        fps=fps,
        features=features,
        root=root,
        robot_type=robot_type,
        use_videos=use_videos,
        # PNG writes of the frames overlap the simulation.
        image_writer_threads=2 if use_videos else 0,
        video_backend="pyav",
    )


def check_new_folder(root: Path, *, option: str) -> None:
    """Raises :class:`DatasetError` unless ``root`` is a dataset, an empty folder or
    nothing yet (then it must be creatable: no file in its place)."""
    root = Path(root)
    if _is_dataset(root):
        return
    if root.exists() and not root.is_dir():
        raise DatasetError(f"{option} {root}: a file, not a folder; name a folder")
    if root.is_dir() and any(root.iterdir()):
        raise DatasetError(
            f"{option} {root}: the folder is not empty and holds no LeRobot dataset "
            "(no meta/info.json); name a new folder or an existing dataset"
        )
    if not root.exists():
        # Created when the first frame comes, long after the checks: refuse now a folder
        # that cannot be made.
        parent = root.absolute().parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
            raise DatasetError(
                f"{option} {root}: cannot be created ({parent} is not a writable folder)"
            )


def check_append(root: Path, features: dict, fps: int, *, option: str) -> None:
    """Raises :class:`DatasetError` unless the dataset at ``root`` has these features
    and rate (read from its ``meta/info.json``, without lerobot)."""
    try:
        info = json.loads((root / "meta" / "info.json").read_text())
        have, have_fps = info["features"], info["fps"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise DatasetError(f"{option} {root}: meta/info.json unreadable: {e}") from None
    if have_fps != fps:
        raise DatasetError(
            f"{option} {root}: the dataset was recorded at {have_fps} fps, this run records "
            f"at {fps} (--record-rate-hz); append only with the same rate"
        )
    mine, theirs = _comparable(features), _comparable(have)
    for key in sorted(set(mine) | set(theirs)):
        if key not in theirs:
            raise DatasetError(
                f"{option} {root}: the dataset has no feature {key!r} (this run records it: "
                "other --cameras or robots?); append only with the same features"
            )
        if key not in mine:
            raise DatasetError(
                f"{option} {root}: the dataset has feature {key!r}, which this run does not "
                "record (other --cameras or robots?); append only with the same features"
            )
        if mine[key] != theirs[key]:
            raise DatasetError(
                f"{option} {root}: feature {key!r} differs (dataset {theirs[key]}, this run "
                f"{mine[key]}); append only with the same features"
            )


def _json_ready(value):
    """``value`` with numpy scalars and arrays as Python numbers and lists, non-finite
    floats as ``None`` (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist())
    if isinstance(value, np.generic):
        return _json_ready(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class EpisodeWriter:
    """Writes frames into a ``LeRobotDataset`` as they come, one episode at a time.

    Use as the recorder's sink (``writer.add``); :meth:`save` ends the episode with its
    metadata, :meth:`discard` drops it, :meth:`close` finalizes the dataset (always call
    it: LeRobot writes its parquet footers there).

    Args:
        dataset: an open ``LeRobotDataset``.
    """

    def __init__(self, dataset):
        self.dataset = dataset
        self.root = Path(dataset.root)
        self.task = ""
        self.frames = 0
        self.t_first = 0.0
        self.t_last = None
        self.saved: list[int] = []

    def start(self, task: str) -> None:
        """Begins an episode; its frames carry ``task``."""
        self.task = task
        self.frames = 0
        self.t_last = None

    def add(self, t: float, frame: dict) -> None:
        """Adds one frame, stamped with the simulated time ``t`` (s) since the episode's
        first frame."""
        if self.frames == 0:
            self.t_first = t
        frame = dict(frame)
        frame["task"] = self.task
        self.dataset.add_frame(frame)
        # LeRobot stamps frame k at k / fps (add_frame refuses a timestamp of ours): the
        # simulated time instead, which a periodic publish event makes the same to
        # rounding; a frame that came late would show here, not be hidden.
        self.dataset.episode_buffer["timestamp"][-1] = float(t - self.t_first)
        self.frames += 1
        self.t_last = t

    def save(self, metadata: dict, mapping=None) -> int:
        """Saves the episode (encodes its videos) with ``metadata`` as its line of
        :data:`EPISODES_FILE`, and ``mapping`` (a ``Mapping`` with ``save``) beside it;
        returns its index."""
        index = int(self.dataset.meta.total_episodes)
        self.dataset.save_episode(parallel_encoding=False)
        record = {"episode_index": index, "length": self.frames, "task": self.task}
        if mapping is not None and hasattr(mapping, "save"):
            path = self.root / "mappings" / f"episode_{index:06d}.npz"
            path.parent.mkdir(parents=True, exist_ok=True)
            mapping.save(path)
            record["mapping_file"] = str(path.relative_to(self.root))
        record.update(metadata)
        with open(self.root / EPISODES_FILE, "a", encoding="utf-8") as f:
            f.write(json.dumps(_json_ready(record), allow_nan=False) + "\n")
        self.saved.append(index)
        self.frames = 0
        return index

    def discard(self) -> None:
        """Drops the frames of the episode under way (a trial that failed or was
        stopped)."""
        if self.dataset.episode_buffer is not None and self.dataset.episode_buffer["size"]:
            self.dataset.clear_episode_buffer()
        self.frames = 0

    def close(self) -> None:
        """Finalizes the dataset: what was saved loads back."""
        self.discard()
        self.dataset.stop_image_writer()
        self.dataset.finalize()


def load_dataset(root: Path, *, option: str = "DATASET"):
    """``LeRobotDataset`` of the folder ``root`` (local, no network; videos decoded with
    pyav, which needs no system FFmpeg)."""
    root = Path(root)
    if not _is_dataset(root):
        raise DatasetError(f"{option} {root}: not a LeRobot dataset (no meta/info.json)")
    lrd = _lerobot()
    try:
        return lrd.LeRobotDataset(REPO_ID, root=root, video_backend="pyav")
    except Exception as e:  # LeRobot's own errors name no field: say which folder
        text = " ".join(str(e).split())
        raise DatasetError(f"{option} {root}: LeRobot cannot load it: {text}") from None


def read_episode_metadata(root: Path) -> list[dict]:
    """The lines of :data:`EPISODES_FILE` (empty if there is none)."""
    path = Path(root) / EPISODES_FILE
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def dataset_summary(root: Path) -> dict:
    """What ``drake-teleop dataset info`` prints: fps, episodes (index, length, duration,
    task, success) and features (key, dtype, shape), as LeRobot loads them."""
    ds = load_dataset(root)
    meta = {m["episode_index"]: m for m in read_episode_metadata(root)}
    episodes = []
    for k in range(ds.meta.total_episodes):
        ep = ds.meta.episodes[k]
        m = meta.get(k, {})
        episodes.append(
            {
                "episode_index": k,
                "length": int(ep["length"]),
                "duration_s": (int(ep["length"]) - 1) / ds.fps,
                "task": ", ".join(ep["tasks"]),
                "method": m.get("method"),
                "success": m.get("success"),
            }
        )
    features = {
        key: {"dtype": ft["dtype"], "shape": list(ft["shape"])}
        for key, ft in ds.meta.features.items()
    }
    return {
        "root": str(root),
        "fps": ds.fps,
        "total_frames": ds.meta.total_frames,
        "episodes": episodes,
        "features": features,
        "robot_type": ds.meta.robot_type,
    }
