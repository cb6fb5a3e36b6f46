"""The flow mapping's checks: of its networks as built or loaded (:class:`MappingFileError`)
and of :meth:`FlowMapping.fit <drake_teleop.mappings.flow.mapping.FlowMapping.fit>`'s arguments
(one-line :class:`MappingInputError` before torch is imported or a step runs)."""

from __future__ import annotations

import math

import numpy as np

from drake_teleop.mappings.base import MappingFileError
from drake_teleop.mappings.poses import (
    MappingInputError,
    Poses,
    check_fit_data,
)


def check_fit_arguments(
    local: Poses,
    remote: Poses,
    *,
    coupling_layers,
    hidden_units,
    lambdas,
    jacobian_samples,
    position_tolerance,
    orientation_tolerance,
    max_seconds,
    max_steps,
    coupling_hidden_layers,
    orientation_hidden_layers,
    orientation_units,
    scale_bound,
    learning_rate,
    initial,
    flow_class: type,
) -> None:
    """Raise :class:`MappingInputError` naming the first bad argument of a flow fit
    (``flow_class``: the :class:`~drake_teleop.mappings.flow.mapping.FlowMapping` class,
    which ``initial`` must be an instance of)."""
    check_fit_data(local, remote)
    for name, v, lo in (
        ("coupling_layers", coupling_layers, 1),
        ("hidden_units", hidden_units, 1),
        ("jacobian_samples", jacobian_samples, 1),
        ("coupling_hidden_layers", coupling_hidden_layers, 1),
        ("orientation_hidden_layers", orientation_hidden_layers, 1),
        ("orientation_units", orientation_units, 1),
    ):
        if not isinstance(v, int | np.integer) or v < lo:
            raise MappingInputError(f"{name} must be an integer >= {lo}, got {v!r}")
    if max_steps is not None and (
        not isinstance(max_steps, int | np.integer) or isinstance(max_steps, bool) or max_steps < 1
    ):
        raise MappingInputError(f"max_steps must be None or an integer >= 1, got {max_steps!r}")
    lam = np.asarray(lambdas, dtype=float)
    if lam.shape != (3,) or not np.isfinite(lam).all() or (lam < 0).any():
        raise MappingInputError(
            f"lambdas must be three finite non-negative numbers, got {lambdas!r}"
        )
    for name, v in (
        ("position_tolerance", position_tolerance),
        ("orientation_tolerance", orientation_tolerance),
        ("max_seconds", max_seconds),
        ("scale_bound", scale_bound),
        ("learning_rate", learning_rate),
    ):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise MappingInputError(f"{name} must be a positive finite number, got {v!r}")
    if initial is not None:
        if not isinstance(initial, flow_class) or initial.dim != local.dim:
            raise MappingInputError(f"initial must be a {local.dim}D FlowMapping, got {initial!r}")
        shapes = [W.shape for layers in initial._couplings for W, _ in layers]
        want = (
            [(hidden_units, local.dim - 1)]
            + [(hidden_units, hidden_units)] * (coupling_hidden_layers - 1)
            + [(2, hidden_units)]
        ) * coupling_layers
        o_want = (
            [(orientation_units, local.dim)]
            + [(orientation_units, orientation_units)] * (orientation_hidden_layers - 1)
            + [(1 if local.dim == 2 else 3, orientation_units)]
        )
        if shapes != want or [W.shape for W, _ in initial._orientation] != o_want:
            raise MappingInputError(
                "initial's networks do not have the architecture of this fit "
                "(coupling_layers, hidden_units, coupling_hidden_layers, "
                "orientation_hidden_layers, orientation_units)"
            )


def check_networks(m) -> None:
    """Raise :class:`MappingFileError` where a :class:`FlowMapping`'s weights or
    normalisation (as built or loaded) cannot be a flow of its dimension."""
    D = m.dim
    if not (m._spread > 0 and math.isfinite(m._spread)):
        raise MappingFileError(f"spread must be positive, got {m._spread}")
    if not (m._S > 0 and math.isfinite(m._S)):
        raise MappingFileError(f"scale_bound must be positive, got {m._S}")
    if not m._couplings:
        raise MappingFileError("a flow needs at least one coupling layer")

    def chain(layers, n_in, n_out, what):
        if not layers:
            raise MappingFileError(f"{what} has no layers")
        width = n_in
        for j, (W, b) in enumerate(layers):
            if W.ndim != 2 or W.shape[1] != width or b.shape != (W.shape[0],):
                raise MappingFileError(
                    f"{what} layer {j}: weight {W.shape} / bias {b.shape} "
                    f"do not fit an input of width {width}"
                )
            if not (np.isfinite(W).all() and np.isfinite(b).all()):
                raise MappingFileError(f"{what} layer {j} has non-finite weights")
            width = W.shape[0]
        if width != n_out:
            raise MappingFileError(f"{what} outputs {width} values, expected {n_out}")

    for k, layers in enumerate(m._couplings):
        chain(layers, D - 1, 2, f"coupling {k}")
    chain(m._orientation, D, 1 if D == 2 else 3, "orientation network")
    for name, v in (("center", m._center), ("offset", m._offset)):
        if not np.isfinite(v).all():
            raise MappingFileError(f"{name} is not finite")
