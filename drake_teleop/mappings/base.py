"""The contract every motion mapping implements, and its file format.

A mapping is the pair of the paper's eqs. (1)-(3): a diffeomorphism ``phi_x`` of
positions and a position-dependent orientation offset ``g(x)``, so that

    x' = phi_x(x),        q' = g(x) * q,
    v' = J(x) v,          w' = R(g(x)) w + w_g,   w_g = W(x) v,

where ``J = d phi_x / dx`` and ``W(x)`` (3 x D) maps a velocity of ``x`` to the angular
velocity, in the world frame, of ``g(x(t))``: ``w_g = 2 * vec(dg/dt * conj(g))``.
Subclasses implement three primitives on validated batches; this class does the
argument checks, the single/batch handling and the velocity algebra.

Files are ``.npz`` archives holding only numeric arrays plus one JSON string (format
name, version, kind, configuration, fit report); loading executes no code.
"""

from __future__ import annotations

import abc
import dataclasses
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from drake_teleop.common.errors import InputError
from drake_teleop.common.io import savez_atomic
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import (
    as_points,
    as_unit_quaternions,
    as_vectors,
)

FILE_FORMAT = "drake_teleop.mapping"
FILE_VERSION = 1

_REGISTRY: dict[str, type[Mapping]] = {}


class MappingFileError(InputError):
    """A file is not a mapping this version of drake_teleop can load."""


@dataclass
class FitReport:
    """How well a fitted mapping meets its data.

    Attributes:
        position_error_m: mean ``||phi_x(x_i) - x'_i||`` at the fitted points (paper eq. 8a).
        orientation_error_rad: mean full rotation angle ``2 d(g(x_i) q_i, q'_i)``.
        train_time_s: wall-clock fitting time.
        converged: both errors reached their tolerances.
        kernels: number of locally weighted translations/rotations (iterative) or coupling
            layers (flow); ``None`` where it does not apply.
        iterations: optimisation iterations or training steps.
        max_position_error_m: worst point's position error.
        max_orientation_error_rad: worst point's rotation angle error.
        extra: method-specific details (JSON-serialisable).
        merged_points: groups of input pose indices that coincided (closer than
            ``poses.MERGE_DISTANCE``, with agreeing targets) and were fitted as one pair;
            the errors above are over the pairs fitted.
    """

    position_error_m: float
    orientation_error_rad: float
    train_time_s: float
    converged: bool
    kernels: int | None = None
    iterations: int | None = None
    max_position_error_m: float | None = None
    max_orientation_error_rad: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    merged_points: list[list[int]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FitReport:
        """A report from :meth:`to_dict`'s output, each field's type checked.

        Raises:
            MappingFileError: ``d`` is not a mapping, lacks a required field, or a field
                has the wrong type (the message names it).
        """
        if not isinstance(d, dict):
            raise MappingFileError(f"fit_report must be a mapping, got {type(d).__name__}")

        def number(x):
            return isinstance(x, int | float) and not isinstance(x, bool)

        checks = {
            "position_error_m": (number, "a number"),
            "orientation_error_rad": (number, "a number"),
            "train_time_s": (number, "a number"),
            "converged": (lambda x: isinstance(x, bool), "true or false"),
            "kernels": (
                lambda x: x is None or (isinstance(x, int) and not isinstance(x, bool)),
                "an integer or null",
            ),
            "iterations": (
                lambda x: x is None or (isinstance(x, int) and not isinstance(x, bool)),
                "an integer or null",
            ),
            "max_position_error_m": (lambda x: x is None or number(x), "a number or null"),
            "max_orientation_error_rad": (lambda x: x is None or number(x), "a number or null"),
            "extra": (lambda x: isinstance(x, dict), "a mapping"),
            "merged_points": (
                lambda x: (
                    isinstance(x, list)
                    and all(
                        isinstance(g, list)
                        and all(isinstance(i, int) and not isinstance(i, bool) for i in g)
                        for g in x
                    )
                ),
                "a list of lists of integers",
            ),
        }
        required = ("position_error_m", "orientation_error_rad", "train_time_s", "converged")
        for name in required:
            if name not in d:
                raise MappingFileError(f"fit_report has no field {name!r}")
        for name, (ok, want) in checks.items():
            if name in d and not ok(d[name]):
                raise MappingFileError(f"fit_report field {name!r} must be {want}, got {d[name]!r}")
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


def register_mapping(cls: type[Mapping]) -> type[Mapping]:
    """Class decorator: make ``load_mapping`` know files of ``cls.kind``."""
    _REGISTRY[cls.kind] = cls
    return cls


def mapping_errors(mapping: Mapping, local, remote) -> tuple[np.ndarray, np.ndarray]:
    """Per-point position error (m) and full rotation angle error (rad) of ``mapping``."""
    p2, q2 = mapping.forward(local.positions, local.quaternions)
    return (np.linalg.norm(p2 - remote.positions, axis=1), quat.angle(q2, remote.quaternions))


class Mapping(abc.ABC):
    """Base class of all motion mappings. See the module docstring for the maths.

    Far from all fitted objects every concrete mapping tends to a fixed transform: the
    identity for the iterative mapping (its kernels vanish), a rigid transform for
    ``DirectMapping``.
    """

    kind: ClassVar[str]

    def __init__(self, dim: int, fit_report: FitReport | None = None):
        if dim not in (2, 3):
            raise ValueError(f"dimension must be 2 or 3, got {dim}")
        self._dim = dim
        self._fit_report = fit_report

    # ----- primitives for subclasses: validated (M, D) / (M, 4) float64 batches -----
    @abc.abstractmethod
    def _pose(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(phi_x(p), g(p))``."""

    @abc.abstractmethod
    def _inverse_pose(self, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(p, g(p))`` with ``p = phi_x^-1(p2)``."""

    @abc.abstractmethod
    def _derivatives(self, p: np.ndarray):
        """``(phi_x(p), g(p), J (M, D, D), W (M, 3, D))``."""

    @abc.abstractmethod
    def _arrays(self) -> dict[str, np.ndarray]:
        """Numeric parameters to save."""

    @abc.abstractmethod
    def _config(self) -> dict[str, Any]:
        """JSON-serialisable settings to save."""

    @classmethod
    @abc.abstractmethod
    def _from_saved(
        cls,
        dim: int,
        config: dict[str, Any],
        arrays: dict[str, np.ndarray],
        fit_report: FitReport | None,
    ) -> Mapping:
        """Rebuild from what ``_arrays`` and ``_config`` returned."""

    # Fused paths; subclasses may override these for speed.
    def _forward_pose(self, p, q):
        """``(phi_x(p), g(p) * q)``."""
        p2, g = self._pose(p)
        return p2, quat.multiply(g, q)

    def _backward_pose(self, p2, q2):
        """``(p, conj(g(p)) * q2)`` with ``p = phi_x^-1(p2)``."""
        p, g = self._inverse_pose(p2)
        return p, quat.multiply(quat.conjugate(g), q2)

    def _forward_velocity(self, p, v, w):
        _, g, J, W = self._derivatives(p)
        v2 = np.einsum("mij,mj->mi", J, v)
        w2 = quat.rotate(g, w) + np.einsum("mij,mj->mi", W, v)
        return v2, w2

    def _backward_velocity(self, p2, v2, w2):
        p, _ = self._inverse_pose(p2)
        _, g, J, W = self._derivatives(p)
        v = np.linalg.solve(J, v2[..., None])[..., 0]
        w = quat.rotate(quat.conjugate(g), w2 - np.einsum("mij,mj->mi", W, v))
        return v, w

    def _forward_pose_and_velocity(self, p, q, v, w):
        """``(p2, q2, v2, w2)``: ``_forward_pose`` and ``_forward_velocity`` at once."""
        p2, q2 = self._forward_pose(p, q)
        return (p2, q2, *self._forward_velocity(p, v, w))

    def _backward_pose_and_velocity(self, p2, q2, v2, w2):
        """``(p, q, v, w)``: ``_backward_pose`` and ``_backward_velocity`` at once."""
        p, q = self._backward_pose(p2, q2)
        return (p, q, *self._backward_velocity(p2, v2, w2))

    def _shared_backward_pose_and_velocity(self, p2, q2, v2, w2):
        """The generic ``_backward_pose`` and ``_backward_velocity`` sharing their one
        inversion ``p = phi_x^-1(p2)``: the same floats as the two apart (for a subclass
        that overrides neither)."""
        p, g = self._inverse_pose(p2)
        q = quat.multiply(quat.conjugate(g), q2)
        _, g, J, W = self._derivatives(p)
        v = np.linalg.solve(J, v2[..., None])[..., 0]
        w = quat.rotate(quat.conjugate(g), w2 - np.einsum("mij,mj->mi", W, v))
        return p, q, v, w

    # ----- public API -----
    @property
    def dim(self) -> int:
        """Workspace dimension D (2 or 3)."""
        return self._dim

    @property
    def fit_report(self) -> FitReport | None:
        """Errors and timing of the fit (``None`` for a mapping that was not fitted)."""
        return self._fit_report

    def _points(self, p, name):
        return as_points(p, self._dim, name)

    def _quats(self, q, count, name):
        return as_unit_quaternions(q, name, count=count, planar=self._dim == 2)

    def forward(self, p, q):
        """Map local poses to remote poses: ``(phi_x(p), g(p) * q)``.

        Args:
            p: ``(M, D)`` or ``(D,)`` local positions.
            q: ``(M, 4)`` or ``(4,)`` local unit quaternions ``[w, x, y, z]``.

        Returns:
            ``(p2, q2)`` with the shapes of the inputs.
        """
        P, single = self._points(p, "p")
        Q = self._quats(q, len(P), "q")
        p2, q2 = self._forward_pose(P, Q)
        return (p2[0], q2[0]) if single else (p2, q2)

    def backward(self, p2, q2):
        """Map remote poses back to local poses: ``(phi_x^-1(p2), conj(g(p)) * q2)``."""
        P2, single = self._points(p2, "p2")
        Q2 = self._quats(q2, len(P2), "q2")
        p, q = self._backward_pose(P2, Q2)
        return (p[0], q[0]) if single else (p, q)

    def jacobian(self, p):
        """``J = d phi_x / dx`` at ``p``: ``(M, D, D)``, or ``(D, D)`` for a single point."""
        P, single = self._points(p, "p")
        J = self._derivatives(P)[2]
        return J[0] if single else J

    def forward_velocity(self, p, q, v, w):
        """Map a local twist to the remote side (world frame).

        Args:
            p, q: local pose(s) as in ``forward``.
            v: ``(M, D)`` linear velocity of the local end effector.
            w: ``(M, 3)`` angular velocity (in 2D only the z part is meaningful).

        Returns:
            ``(v2, w2)``: ``v2 = J v``, ``w2 = R(g) w + W v``.
        """
        P, single = self._points(p, "p")
        self._quats(q, len(P), "q")
        V = as_vectors(v, len(P), self._dim, "v")
        Wv = as_vectors(w, len(P), 3, "w")
        v2, w2 = self._forward_velocity(P, V, Wv)
        return (v2[0], w2[0]) if single else (v2, w2)

    def backward_velocity(self, p2, q2, v2, w2):
        """Map a remote twist back to the local side: ``v = J^-1 v2``,
        ``w = R(g)^T (w2 - W v)``, with ``J, g, W`` at ``p = phi_x^-1(p2)``."""
        P2, single = self._points(p2, "p2")
        self._quats(q2, len(P2), "q2")
        V2 = as_vectors(v2, len(P2), self._dim, "v2")
        W2 = as_vectors(w2, len(P2), 3, "w2")
        v, w = self._backward_velocity(P2, V2, W2)
        return (v[0], w[0]) if single else (v, w)

    def forward_with_velocity(self, p, q, v, w):
        """``forward`` and ``forward_velocity`` of one pose and twist in one call:
        ``(p2, q2, v2, w2)``, the same values as the two calls, sharing what they share
        (a mapping system evaluates both every sample)."""
        P, single = self._points(p, "p")
        Q = self._quats(q, len(P), "q")
        V = as_vectors(v, len(P), self._dim, "v")
        Wv = as_vectors(w, len(P), 3, "w")
        out = self._forward_pose_and_velocity(P, Q, V, Wv)
        return tuple(a[0] for a in out) if single else out

    def backward_with_velocity(self, p2, q2, v2, w2):
        """``backward`` and ``backward_velocity`` in one call: ``(p, q, v, w)``, the same
        values as the two calls, with one inversion of ``phi_x`` instead of two."""
        P2, single = self._points(p2, "p2")
        Q2 = self._quats(q2, len(P2), "q2")
        V2 = as_vectors(v2, len(P2), self._dim, "v2")
        W2 = as_vectors(w2, len(P2), 3, "w2")
        out = self._backward_pose_and_velocity(P2, Q2, V2, W2)
        return tuple(a[0] for a in out) if single else out

    def save(self, path, *, overwrite: bool = False) -> Path:
        """Write the mapping to ``path`` (an ``.npz`` archive).

        Raises:
            FileExistsError: ``path`` exists and ``overwrite`` is False.
        """
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
        meta = {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "kind": self.kind,
            "dim": self._dim,
            "config": self._config(),
            "fit_report": None if self._fit_report is None else self._fit_report.to_dict(),
        }
        arrays = {f"a_{k}": np.asarray(v) for k, v in self._arrays().items()}
        # A temporary file then a rename (drake_teleop.common.io): a crash never leaves half a file.
        return savez_atomic(path, compressed=False, meta=np.array(json.dumps(meta)), **arrays)

    def __repr__(self) -> str:
        r = self._fit_report
        fit = (
            ""
            if r is None
            else (
                f", position_error_m={r.position_error_m:.3g}, "
                f"orientation_error_rad={r.orientation_error_rad:.3g}"
            )
        )
        return f"{type(self).__name__}(dim={self._dim}{fit})"


def load_mapping(path) -> Mapping:
    """Load a mapping written by ``Mapping.save`` (any kind).

    Raises:
        FileNotFoundError: no such file.
        MappingFileError: the file is corrupt, foreign, or from another format version.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no mapping file at {path}")
    try:
        # Opened here, not by np.load: np.load leaves its own handle open when the archive
        # is unreadable (a truncated file), until the garbage collector finds it.
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:
            if "meta" not in z.files:
                raise MappingFileError(f"{path} is not a drake_teleop mapping file (no metadata)")
            meta = json.loads(str(z["meta"][()]))
            arrays = {k[2:]: z[k] for k in z.files if k.startswith("a_")}
    except MappingFileError:
        raise
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, TypeError) as e:
        why = " ".join(str(e).split()) or type(e).__name__  # one line
        raise MappingFileError(
            f"{path} is not a readable drake_teleop mapping file (truncated or corrupt?): {why}"
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != FILE_FORMAT:
        raise MappingFileError(f"{path} is not a drake_teleop mapping file")
    if meta.get("version") != FILE_VERSION:
        raise MappingFileError(
            f"{path} has mapping format version {meta.get('version')!r}; "
            f"this drake_teleop reads version {FILE_VERSION}"
        )
    cls = _REGISTRY.get(meta.get("kind"))
    if cls is None:
        raise MappingFileError(
            f"{path} holds an unknown mapping kind {meta.get('kind')!r}; known: {sorted(_REGISTRY)}"
        )
    report = meta.get("fit_report")
    try:
        report = None if report is None else FitReport.from_dict(report)
    except MappingFileError as e:
        raise MappingFileError(f"{path}: {e}") from None
    try:
        return cls._from_saved(int(meta["dim"]), meta.get("config") or {}, arrays, report)
    except MappingFileError:
        raise
    except (KeyError, ValueError, TypeError, IndexError) as e:
        raise MappingFileError(f"{path}: {meta.get('kind')} mapping data is corrupt: {e}") from e
