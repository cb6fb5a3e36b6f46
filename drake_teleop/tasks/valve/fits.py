"""The valve experiment's mappings: fit settings, the direct baseline, the NN cache.

The NN (flow) mappings take tens of seconds to train, so :func:`fit_mapping` caches them
on disk. The cache only ever holds converged mappings, each file named by a key of the
scene, the fit settings, the mapping file-format version, the training code's version
(:data:`drake_teleop.mappings.flow.mapping.TRAINING_VERSION`) and :data:`CACHE_VERSION`. A file is
trusted only after it loads, says it is this key's entry, says it converged, and meets the
tolerances again at this scene's grasp poses; anything else (corrupt, foreign,
unconverged, stale: trained by another version) is one :class:`CacheWarning` line and a
retraining. Writes are atomic (temporary file + rename), so two processes filling the same
cache at once each read either nothing or a whole file.
"""

import dataclasses
import hashlib
import json
import os
import warnings
from pathlib import Path

import numpy as np

from drake_teleop.common import interrupt
from drake_teleop.mappings import (
    DirectMapping,
    FlowMapping,
    IterativeMapping,
    MappingFileError,
    Poses,
    load_mapping,
)
from drake_teleop.mappings.base import FILE_VERSION, mapping_errors
from drake_teleop.mappings.flow.mapping import TRAINING_VERSION
from drake_teleop.mappings.poses import weighted_orientation_error
from drake_teleop.refit.mapping_updater_config import MappingUpdaterConfig
from drake_teleop.refit.online_refit import OnlineRefit
from drake_teleop.refit.refit_worker import RefitCancelled
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import base_transform, fit_poses, grasp_poses

#: Methods the experiment compares: the paper's two mappings and its baseline. ``"nn"`` is
#: the paper's neural-network method, a Real NVP flow (:class:`FlowMapping`, kind "flow").
METHODS = ("iterative", "nn", "direct")

#: Version of the cache's layout (file names, the ``cache`` record in the fit report).
CACHE_VERSION = 2

#: Cache entries are ``flow_<scene and settings>_<versions>.npz`` (before cache version 2:
#: ``flow_<scene and settings>.npz``, listed as stale and cleared too).
CACHE_GLOB = "flow_*.npz"


class CacheWarning(UserWarning):
    """A cache entry could not be trusted and the mapping is retrained."""


def scene_hash(scene: ValveSceneConfig, settings: dict) -> str:
    """A short stable hash of a scene and fit settings (the first half of the cache key)."""
    blob = json.dumps(
        {"scene": dataclasses.asdict(scene), "settings": settings}, sort_keys=True, default=float
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def versions_hash() -> str:
    """A short hash of the versions a cached mapping depends on (the second half of the key):
    the mapping file format, the training code, and the cache layout."""
    blob = json.dumps(_versions(FILE_VERSION, TRAINING_VERSION), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:8]


def _versions(file_version, training_version) -> dict:
    return {"file": file_version, "training": training_version, "cache": CACHE_VERSION}


def cache_key(scene: ValveSceneConfig, settings: dict) -> str:
    """The cache key: ``<scene_hash>_<versions_hash>``."""
    return f"{scene_hash(scene, settings)}_{versions_hash()}"


def default_cache_dir() -> Path:
    """Where trained NN mappings are cached: ``$DRAKE_TELEOP_CACHE`` or
    ``~/.cache/drake_teleop/mappings``."""
    env = os.environ.get("DRAKE_TELEOP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "drake_teleop" / "mappings"


#: Fit settings per method (the paper's parameters; ``N_s = 1``).
ITERATIVE_SETTINGS = dict(
    mu=0.6,
    beta_position=0.95,
    beta_orientation=0.9,
    position_tolerance=1e-3,
    orientation_tolerance=0.025,
)
NN_SETTINGS = dict(position_tolerance=1e-3, orientation_tolerance=0.025, seed=0, max_seconds=120.0)
#: The online NN fine-tune (not in the paper) starts at a converged mapping: half the fresh
#: fit's Adam learning rate took 53-73 steps instead of 135-208 after the `moving` scene's
#: move (BENCHMARKS.md), to the same tolerances.
NN_REFIT_SETTINGS = {**NN_SETTINGS, "learning_rate": 5e-3}


def direct_mapping(scene: ValveSceneConfig):
    """The baseline: the fixed rigid transform between the two robot bases."""
    X = base_transform(scene)
    return DirectMapping(X.rotation().ToQuaternion().wxyz(), X.translation())


def check_entry(path: Path, key: str | None, local, remote, settings: dict):
    """Load a cache entry and say why it cannot be used.

    Args:
        path: the entry's file.
        key: the key it must carry (``None``: any key, as ``cache list`` checks).
        local, remote: the fit data it must meet (``None``: the poses stored in the entry).
        settings: the fit settings (their tolerances are checked again).

    Returns:
        ``(mapping, None)`` for a usable entry, ``(None, reason)`` otherwise; ``reason``
        starts with ``corrupt``, ``foreign``, ``stale``, ``unconverged`` or ``does not fit``.
    """
    try:
        m = load_mapping(path)
    except (MappingFileError, OSError) as e:
        msg = str(e)
        if "format version" in msg:
            return None, f"stale (another mapping file version): {msg}"
        return None, f"corrupt: {msg}"
    if not isinstance(m, FlowMapping):
        return None, f"foreign: holds a {m.kind} mapping, not a flow"
    report = m.fit_report
    record = (report.extra or {}).get("cache") if report is not None else None
    if not isinstance(record, dict):
        return None, "foreign: no cache record in its fit report"
    if record.get("versions") != _versions(FILE_VERSION, TRAINING_VERSION):
        return None, (
            f"stale: written with versions {record.get('versions')}, this drake_teleop has "
            f"{_versions(FILE_VERSION, TRAINING_VERSION)}"
        )
    if key is not None and record.get("key") != key:
        return None, f"foreign: it says it is entry {record.get('key')!r}"
    if not report.converged:
        return None, "unconverged: its fit report says converged = false"
    if local is None:
        try:
            data = record["fit_data"]
            weights = data.get("orientation_weights")  # absent in entries of all-1 weights
            local = Poses(data["local_positions"], data["local_quaternions"], weights)
            remote = Poses(data["remote_positions"], data["remote_quaternions"], weights)
        except (KeyError, TypeError, ValueError) as e:
            return None, f"foreign: no readable fit data ({e})"
    ep, eq = mapping_errors(m, local, remote)
    eq_mean = weighted_orientation_error(eq, local.orientation_weights)[0]
    pos_tol, ori_tol = settings["position_tolerance"], settings["orientation_tolerance"]
    if not (ep.mean() <= pos_tol and eq_mean <= ori_tol):
        return None, (
            f"does not fit the grasp poses: mean errors {ep.mean() * 1e3:.3g} mm, "
            f"{eq_mean:.3g} rad (tolerances {pos_tol * 1e3:g} mm, {ori_tol:g} rad)"
        )
    return m, None


def _store(m, path: Path, key: str, local, remote) -> bool:
    """Write a converged mapping as entry ``key`` (atomically); False if not written."""
    report = m.fit_report
    if report is None or not report.converged:
        return False
    report.extra["cache"] = {
        "key": key,
        "versions": _versions(FILE_VERSION, TRAINING_VERSION),
        "fit_data": {
            "local_positions": np.asarray(local.positions).tolist(),
            "local_quaternions": np.asarray(local.quaternions).tolist(),
            "remote_positions": np.asarray(remote.positions).tolist(),
            "remote_quaternions": np.asarray(remote.quaternions).tolist(),
            "orientation_weights": np.asarray(local.orientation_weights).tolist(),
        },
    }
    try:
        # overwrite: the entry is ours; a bad one was just reported, and a process that
        # raced us wrote an equally valid mapping. The rename is atomic either way.
        m.save(path, overwrite=True)
    except OSError:
        return False  # An unwritable cache only costs the next run a retraining.
    return True


def fit_mapping(
    method: str,
    scene: ValveSceneConfig,
    *,
    cache_dir: Path | None = None,
    nn_settings: dict | None = None,
    iterative_settings: dict | None = None,
    progress: bool = False,
):
    """The local -> remote mapping ``method`` uses in ``scene``.

    Args:
        method: ``"iterative"``, ``"nn"`` or ``"direct"``.
        scene: the (possibly perturbed) scene; the fit data are its grasp poses, plus
            the handle ends and via-points where it has them (:func:`fit_poses`).
        cache_dir: where NN mappings are cached (default :func:`default_cache_dir`); pass
            ``cache_dir=False`` to skip the cache. See the module docstring.
        nn_settings: overrides of :data:`NN_SETTINGS` (``FlowMapping.fit`` options).
        iterative_settings: overrides of :data:`ITERATIVE_SETTINGS`
            (``IterativeMapping.fit`` options: ``mu``, ``beta_position``, ...).
        progress: show the NN training progress bar.

    Returns:
        ``(mapping, info)`` where ``info`` says ``{"cached": bool, "path": str | None}``
        (``path``: the cache entry read or written) and, when an entry was rejected,
        ``"cache_rejected"``: why.

    Warns:
        CacheWarning: an entry was corrupt, foreign, stale, unconverged or did not fit
            (one line; the mapping is retrained), or a trained mapping did not converge
            and is not cached.
    """
    if method == "direct":
        return direct_mapping(scene), {"cached": False, "path": None}
    local, remote = fit_poses(scene)
    if method == "iterative":
        settings = {**ITERATIVE_SETTINGS, **(iterative_settings or {})}
        return IterativeMapping.fit(local, remote, **settings), {
            "cached": False,
            "path": None,
        }
    if method != "nn":
        raise ValueError(f"unknown method {method!r}; choose from {METHODS}")
    settings = {**NN_SETTINGS, **(nn_settings or {})}
    return cached_flow_fit(
        local, remote, settings, scene_hash(scene, settings), cache_dir=cache_dir,
        progress=progress,
    )  # fmt: skip


def fit_data_hash(local, remote, settings: dict) -> str:
    """A short stable hash of fit data and settings: the first half of the cache key of a
    mapping fitted on poses that no valve scene names (a task's frames)."""

    def arrays(poses) -> list:
        w = poses.orientation_weights
        return [
            np.asarray(poses.positions).tolist(),
            np.asarray(poses.quaternions).tolist(),
            None if w is None else np.asarray(w).tolist(),
        ]

    blob = json.dumps(
        {"local": arrays(local), "remote": arrays(remote), "settings": settings},
        sort_keys=True,
        default=float,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cached_flow_fit(
    local, remote, settings: dict, data_hash: str, *, cache_dir=None, progress: bool = False
):
    """The NN mapping fitted on ``local`` -> ``remote`` with ``settings``, from the cache
    when a valid entry is there (:func:`check_entry`), else trained and stored (only if
    it converged).

    Args:
        data_hash: the first half of the cache key (:func:`scene_hash` of a valve scene,
            :func:`fit_data_hash` of other fit data).
        cache_dir: the cache (default :func:`default_cache_dir`); ``False``: no cache.
        progress: show the training progress bar.

    Returns:
        ``(mapping, info)`` as :func:`fit_mapping`'s.
    """
    info: dict = {"cached": False, "path": None}
    path = None
    if cache_dir is not False:
        cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        key = f"{data_hash}_{versions_hash()}"
        path = cache_dir / f"flow_{key}.npz"
        candidates = [path] if path.is_file() else []
        # Entries of these fit data and settings written by other versions: stale.
        candidates += [p for p in sorted(cache_dir.glob(f"flow_{data_hash}_*.npz")) if p != path]
        old_layout = cache_dir / f"flow_{data_hash}.npz"  # before CACHE_VERSION 2
        candidates += [old_layout] if old_layout.is_file() else []
        for p in candidates:
            if p == old_layout:
                m, why = None, "stale: an older cache layout (no versions in its name)"
            else:
                m, why = check_entry(p, key, local, remote, settings)
            if m is not None:
                return m, {"cached": True, "path": str(p)}
            info["cache_rejected"] = why
            warnings.warn(f"mapping cache entry {p}: {why}; retraining", CacheWarning, stacklevel=2)
    # A stop request (Ctrl-C) ends training early; the mapping is then unconverged.
    m = FlowMapping.fit(
        local, remote, progress=progress, callback=interrupt.raise_if_requested, **settings
    )
    if path is not None:
        if _store(m, path, key, local, remote):
            info["path"] = str(path)
            # The new entry replaces the rejected ones of other versions (they would only
            # warn again on every run).
            for p in candidates:
                if p != path:
                    p.unlink(missing_ok=True)
        elif not m.fit_report.converged:
            warnings.warn(
                f"the NN mapping did not converge; not cached (at {path})",
                CacheWarning,
                stacklevel=2,
            )
    return m, info


def cache_entries(cache_dir: Path | None = None) -> list[dict]:
    """Each cache entry with its size, time and status (``ok`` or why it is unusable).

    The check is the one :func:`fit_mapping` makes, against the fit data stored in the
    entry (the scene is not known here).
    """
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    out = []
    for p in sorted(cache_dir.glob(CACHE_GLOB)):
        st = p.lstat() if p.is_symlink() and not p.exists() else p.stat()
        if not p.is_file():  # a folder, or a link to nothing, named like an entry
            kind = "a folder" if p.is_dir() else "a dangling symbolic link"
            out.append(
                {
                    "path": p,
                    "bytes": st.st_size,
                    "mtime": st.st_mtime,
                    "status": f"not a file: {kind}",
                }
            )
            continue
        if p.stem.count("_") != 2:
            m, why = None, "stale: an older cache layout (no versions in its name)"
        else:
            m, why = check_entry(p, None, None, None, NN_SETTINGS)
        if m is not None and p.stem.split("_", 1)[1] != (m.fit_report.extra["cache"]["key"]):
            m, why = None, "foreign: its name and its key differ"
        if m is not None and not p.stem.endswith(versions_hash()):
            m, why = None, "stale: another versions hash"
        out.append(
            {
                "path": p,
                "bytes": st.st_size,
                "mtime": st.st_mtime,
                "status": "ok" if m is not None else why,
            }
        )
    return out


@dataclasses.dataclass(frozen=True)
class RefitFunction:
    """``fit(local, remote, previous, should_stop=None)`` for the online re-fit: the
    iterative mapping from scratch, the NN fine-tuned from the previous mapping's weights
    (``ITERATIVE_SETTINGS`` / ``NN_REFIT_SETTINGS``, no cache: every re-fit trains). A
    module-level object, so that a worker process can unpickle it.

    Attributes:
        method: ``"iterative"`` or ``"nn"``.
        settings: keyword arguments of the fit that replace the defaults above.
    """

    method: str
    settings: tuple = ()

    def __post_init__(self):
        if self.method not in ("iterative", "nn"):
            raise ValueError(f"method {self.method!r} has no mapping to re-fit")

    def __call__(self, local, remote, previous, should_stop=None):
        if self.method == "iterative":
            return IterativeMapping.fit(
                local, remote, **{**ITERATIVE_SETTINGS, **dict(self.settings)}
            )

        def callback(step, *_):
            if should_stop is not None and should_stop():
                raise RefitCancelled(f"superseded after {step} training steps")

        initial = previous if isinstance(previous, FlowMapping) else None
        return FlowMapping.fit(
            local,
            remote,
            progress=False,
            initial=initial,
            callback=callback,
            **{**NN_REFIT_SETTINGS, **dict(self.settings)},
        )


def refit_function(method: str, settings: dict | None = None) -> RefitFunction:
    """The :class:`RefitFunction` of ``method``, ``settings`` laid over its defaults."""
    return RefitFunction(method, tuple((settings or {}).items()))


def online_refit(method: str, scene: ValveSceneConfig, mapping, settings: dict | None = None):
    """The :class:`~drake_teleop.refit.online_refit.OnlineRefit` of a scene with
    events: the grasps are estimated, the via-points stay fixed; ``settings`` override the
    re-fit's (``ITERATIVE_SETTINGS`` / ``NN_REFIT_SETTINGS``)."""
    local, remote = grasp_poses(scene)
    extra_l = extra_r = None
    if scene.via_points:
        n = len(scene.via_points)
        extra_l = Poses([v.local for v in scene.via_points], orientation_weights=np.zeros(n))
        extra_r = Poses([v.remote for v in scene.via_points], orientation_weights=np.zeros(n))
    # The NN fine-tune (a Python training loop, ~1 s) runs in a worker process, off the
    # simulation's GIL; the iterative fit (milliseconds) in a thread, cheaper than a
    # process round trip (BENCHMARKS.md).
    updater = MappingUpdaterConfig(worker="process" if method == "nn" else "thread")
    return OnlineRefit(
        refit_function(method, settings),
        local,
        remote,
        extra_local=extra_l,
        extra_remote=extra_r,
        updater=updater,
    )
