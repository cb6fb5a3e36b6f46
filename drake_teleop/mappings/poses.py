"""Sets of poses (positions and unit quaternions) and the input checks shared by all mappings."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from drake_teleop.common.errors import InputError
from drake_teleop.mappings import quaternion as quat

#: Quaternions whose norm is within this of 1 are normalised; farther ones are rejected.
#: 1e-4 accepts data rounded to six decimals (norm off by up to ~2e-6) and catches
#: quaternions that are not rotations at all.
UNIT_NORM_TOLERANCE = 1e-4
#: In 2D, the x and y parts of a (normalised) quaternion must be within this of 0.
PLANAR_TOLERANCE = 1e-6


class MappingInputError(InputError):
    """An argument to a mapping (fit data or evaluation input) is malformed."""


def check_finite(a: np.ndarray, name: str) -> None:
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise MappingInputError(
            f"{name} contains a non-finite value (NaN or inf) at index {tuple(int(i) for i in bad)}"
        )


def as_unit_quaternions(q, name: str, *, count: int | None = None, planar: bool = False):
    """Validated ``(M, 4)`` unit quaternions (normalised within tolerance)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[None, :]
    if q.ndim != 2 or q.shape[1] != 4:
        raise MappingInputError(
            f"{name} must have shape (M, 4) or (4,) [w, x, y, z]; got {np.shape(q)}"
        )
    if count is not None and q.shape[0] != count:
        raise MappingInputError(f"{name} has {q.shape[0]} rows but the positions have {count}")
    check_finite(q, name)
    n = np.sqrt(np.einsum("ij,ij->i", q, q))
    off = np.abs(n - 1.0)
    if off.max() > UNIT_NORM_TOLERANCE:
        i = int(np.argmax(off))
        raise MappingInputError(
            f"{name}[{i}] has norm {n[i]:.9g}; unit quaternions must have norm 1 within "
            f"{UNIT_NORM_TOLERANCE:g} (normalise them first)"
        )
    q = q / n[:, None]
    if planar and np.abs(q[:, 1:3]).max() > PLANAR_TOLERANCE:
        i = int(np.argmax(np.abs(q[:, 1:3]).max(axis=1)))
        raise MappingInputError(
            f"{name}[{i}] = {q[i]} is not a rotation about z, which a 2D "
            "mapping requires (x and y parts must be 0)"
        )
    return q


def as_points(p, dim: int | None, name: str):
    """Validated ``(M, D)`` float array and whether the input was a single ``(D,)`` point."""
    p = np.asarray(p, dtype=float)
    single = p.ndim == 1
    if single:
        p = p[None, :]
    if p.ndim != 2 or (dim is not None and p.shape[1] != dim) or p.shape[0] == 0:
        want = f"(M, {dim}) or ({dim},)" if dim is not None else "(M, D) with D in {2, 3}"
        raise MappingInputError(f"{name} must have shape {want}; got {np.shape(p)}")
    check_finite(p, name)
    return p, single


def as_vectors(v, count: int, width: int, name: str) -> np.ndarray:
    """Validated ``(count, width)`` float array (a single ``(width,)`` row is accepted)."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[None, :]
    if v.shape != (count, width):
        raise MappingInputError(
            f"{name} must have shape ({count}, {width}) to match the poses; got {np.shape(v)}"
        )
    check_finite(v, name)
    return v


@dataclass(frozen=True, init=False)
class Poses:
    """``N`` poses in ``D`` = 2 or 3 dimensions, some possibly without an orientation.

    A point whose ``orientation_weights`` entry is 0 is a *via-point* (or any other
    orientation-free feature point): the fits place ``phi_x`` through it but ignore its
    orientation, whose quaternion is then only a placeholder (identity by default). The
    mapping still gives an orientation ``g(x)`` everywhere, shaped by the other points.
    Weights in (0, 1) weigh a point's orientation error in the mean the fits minimise (the
    mean is ``sum_i w_i e_i / sum_i w_i``); we chose a weight per point rather than NaN
    quaternions so that every array stays finite (no NaN can leak into a mapping).

    Attributes:
        positions: ``(N, D)`` positions in metres.
        quaternions: ``(N, 4)`` unit quaternions ``[w, x, y, z]``; in 2D rotations about z.
        orientation_weights: ``(N,)`` in [0, 1]; 1 (the default) constrains the point's
            orientation, 0 leaves it free.
    """

    positions: np.ndarray
    quaternions: np.ndarray
    orientation_weights: np.ndarray

    def __init__(self, positions, quaternions=None, orientation_weights=None):
        p = np.asarray(positions, dtype=float)
        if p.ndim != 2 or p.shape[1] not in (2, 3) or p.shape[0] == 0:
            raise MappingInputError(
                f"positions must have shape (N, D) with N >= 1 and D in {{2, 3}}; got "
                f"{np.shape(positions)}"
            )
        check_finite(p, "positions")
        if quaternions is None:
            q = np.tile(quat.IDENTITY, (p.shape[0], 1))
        else:
            q = as_unit_quaternions(
                quaternions, "quaternions", count=p.shape[0], planar=p.shape[1] == 2
            )
        if orientation_weights is None:
            w = np.ones(p.shape[0])
        else:
            w = np.array(orientation_weights, dtype=float).reshape(-1)
            if w.shape != (p.shape[0],):
                raise MappingInputError(
                    f"orientation_weights must have shape ({p.shape[0]},) to match the "
                    f"positions; got {np.shape(orientation_weights)}"
                )
            check_finite(w, "orientation_weights")
            if (w < 0).any() or (w > 1).any():
                i = int(np.flatnonzero((w < 0) | (w > 1))[0])
                raise MappingInputError(
                    f"orientation_weights[{i}] = {w[i]:g}; weights must lie in [0, 1]"
                )
        p = p.copy()
        for a in (p, q, w):
            a.flags.writeable = False
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "quaternions", q)
        object.__setattr__(self, "orientation_weights", w)

    @classmethod
    def from_yaw(cls, positions, yaw) -> Poses:
        """Planar poses from ``(N, 2)`` positions and ``(N,)`` yaw angles in radians."""
        return cls(positions, quat.from_yaw(np.asarray(yaw, dtype=float)))

    @classmethod
    def concatenate(cls, *parts: Poses) -> Poses:
        """The poses of ``parts`` one after the other (weights kept)."""
        return cls(
            np.concatenate([x.positions for x in parts]),
            np.concatenate([x.quaternions for x in parts]),
            np.concatenate([x.orientation_weights for x in parts]),
        )

    def take(self, indices) -> Poses:
        """The poses at ``indices`` (an index array or a boolean mask), their values as they
        are: checked once, they are not normalised again."""
        out = object.__new__(Poses)
        for name in ("positions", "quaternions", "orientation_weights"):
            a = getattr(self, name)[indices]
            a.flags.writeable = False
            object.__setattr__(out, name, a)
        return out

    @property
    def dim(self) -> int:
        return self.positions.shape[1]

    @property
    def oriented(self) -> np.ndarray:
        """``(N,)`` bool: which points constrain the orientation (weight > 0)."""
        return self.orientation_weights > 0

    def __len__(self) -> int:
        return self.positions.shape[0]

    def __repr__(self) -> str:
        free = int(np.count_nonzero(~self.oriented))
        return f"Poses(N={len(self)}, D={self.dim}" + (f", free={free})" if free else ")")


def weighted_orientation_error(errors: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
    """Mean ``sum w e / sum w`` and max (over weighted points) of per-point orientation
    errors; ``(0, 0)`` when no point constrains the orientation."""
    w = np.asarray(weights, dtype=float)
    total = float(w.sum())
    if total <= 0:
        return 0.0, 0.0
    return float(np.dot(w, errors) / total), float(np.max(errors[w > 0]))


#: Fitted local points closer than this (m) are one point: a closed curve sampled with
#: ``linspace(0, 2 pi, n)`` repeats its first point up to rounding, and so do points taken
#: from object geometry or from perception. It is also the narrowest feature a fit is asked
#: to resolve (the iterative fit's rotation kernels are no narrower than the closest pair).
MERGE_DISTANCE = 1e-6
#: Merged points' remote targets agree when their positions are within ``MERGE_DISTANCE``
#: and their orientation offsets (remote times local conjugate) within this angle (rad).
MERGE_ANGLE = 1e-6


@dataclass(frozen=True)
class FitData:
    """Fit data as every fit sees it, after :func:`check_fit_data`.

    Attributes:
        local, remote: the pose pairs to fit: the inputs themselves when no two local
            points coincide, else one pair per group of coinciding points (the group's
            first oriented pair, or its first pair when none constrains the orientation),
            in input order.
        merged: the groups of input indices (ascending, two or more each) that became one
            pair; empty when nothing was merged. The fits report it as
            ``fit_report.merged_points``.
    """

    local: Poses
    remote: Poses
    merged: list[list[int]]


def check_fit_data(local: Poses, remote: Poses) -> FitData:
    """Reject fit data no function can fit, before any training starts, and merge the
    local points that coincide (closer than :data:`MERGE_DISTANCE`) and whose remote
    targets agree: the one input contract of every fit.

    Raises:
        MappingInputError: not two :class:`Poses` of one dimension and length (at least
            2), orientation weights that differ between the sides, or two coinciding local
            points whose remote targets differ (the message names both).
    """
    for name, poses in (("local", local), ("remote", remote)):
        if not isinstance(poses, Poses):
            raise MappingInputError(f"{name} must be a Poses, got {type(poses).__name__}")
    if len(local) != len(remote):
        raise MappingInputError(
            f"local has {len(local)} poses but remote has {len(remote)}; "
            "they must correspond one to one"
        )
    if len(local) < 2:
        raise MappingInputError(f"a mapping needs at least 2 pose pairs; got {len(local)}")
    if local.dim != remote.dim:
        raise MappingInputError(f"local poses are {local.dim}D but remote poses are {remote.dim}D")
    if not np.array_equal(local.orientation_weights, remote.orientation_weights):
        k = int(np.flatnonzero(local.orientation_weights != remote.orientation_weights)[0])
        raise MappingInputError(
            f"pose {k} has orientation weight {local.orientation_weights[k]:g} on the local "
            f"side but {remote.orientation_weights[k]:g} on the remote side; they must be equal"
        )
    groups = _coinciding(local.positions)
    if not groups:
        return FitData(local, remote, [])
    offsets = quat.multiply(remote.quaternions, quat.conjugate(local.quaternions))
    oriented = local.oriented
    keep = np.ones(len(local), dtype=bool)
    for group in groups:
        # The kept pair carries the group's orientation if any member constrains it.
        first = next((i for i in group if oriented[i]), group[0])
        for j in group:
            if j == first:
                continue
            keep[j] = False
            dp = float(np.linalg.norm(remote.positions[j] - remote.positions[first]))
            # A free orientation asks for nothing, so only two constrained ones can conflict.
            both = oriented[j] and oriented[first]
            dq = float(quat.angle(offsets[j], offsets[first])) if both else 0.0
            if not (dp <= MERGE_DISTANCE and dq <= MERGE_ANGLE):
                a, b = sorted((first, j))
                d = float(np.linalg.norm(local.positions[a] - local.positions[b]))
                raise MappingInputError(
                    f"local poses {a} and {b} are {d:.3g} m apart (closer than "
                    f"{MERGE_DISTANCE:g} m: one point) but have different remote targets "
                    f"(position differs by {dp:.3g} m, orientation offset by {dq:.3g} rad); "
                    "no function can map one point to two"
                )
    kept = np.flatnonzero(keep)
    return FitData(local.take(kept), remote.take(kept), [list(map(int, g)) for g in groups])


def _coinciding(p: np.ndarray) -> list[list[int]]:
    """The groups (two or more, ascending, ordered by their first index) of points linked
    by distances below :data:`MERGE_DISTANCE`."""
    pairs = cKDTree(p).query_pairs(MERGE_DISTANCE, output_type="ndarray")
    if len(pairs):
        d = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
        pairs = pairs[d < MERGE_DISTANCE]
    if not len(pairs):
        return []
    root = np.arange(len(p))

    def find(i):
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    for i, j in pairs:
        a, b = find(int(i)), find(int(j))
        if a != b:
            root[max(a, b)] = min(a, b)
    members: dict[int, list[int]] = {}
    for i in range(len(p)):
        members.setdefault(find(i), []).append(i)
    return sorted((g for g in members.values() if len(g) > 1), key=lambda g: g[0])
