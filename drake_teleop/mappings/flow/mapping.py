"""The neural-network mapping of the paper's Section V: a Real NVP position flow and an
orientation network.

Position: ``phi_x`` is a stack of affine coupling layers (Dinh et al., Real NVP). Layer
``k`` updates one coordinate ``b = k mod D`` from the others ``a``::

    x'_b = x_b * exp(s(x_a)) + t(x_a),      x'_a = x_a,

with ``s`` and ``t`` the two outputs of one small tanh MLP and ``s`` bounded by
``S tanh(. / S)``. Each layer's Jacobian is the identity except row ``b``, whose diagonal
entry ``exp(s) > 0``; the product of such matrices is a permuted triangular matrix with
positive determinant ``prod exp(s)``, so ``phi_x`` is a diffeomorphism and its inverse is
exact and closed-form: ``x_b = (x'_b - t(x_a)) exp(-s(x_a))``, layers in reverse order.

Orientation: a fully connected tanh network ``x -> r`` and ``g(x) = exp(pi/2 r)``, trained on
``r_i = (2/pi) log(q'_i * conj(q_i))``. In 2D ``r`` is the z component only, so ``g`` is
always a rotation about z.

Training (``_train`` and the ``_objective``, ``_polish`` and ``_torch``
modules it uses, the only ones that import torch) minimises the paper's ``Q = Q1 + Q2``;
``_train``'s docstring gives the objective and why it takes seconds, not hours.

Evaluation uses the weights copied into one NumPy vector and numba-compiled loops
(``_kernels``) for small batches, vectorised NumPy for large ones, no autograd;
``torch`` is imported only to fit. The NumPy/torch functions ``_flow`` and ``_mlp`` of ``_net``
are the same maths written with array ops: training runs them under torch, large batches
under NumPy, and the tests hold the compiled path to them.
"""

from __future__ import annotations

import time

import numpy as np

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.base import (
    FitReport,
    Mapping,
    MappingFileError,
    register_mapping,
)
from drake_teleop.mappings.flow import _budget, _kernels
from drake_teleop.mappings.flow._checks import (
    check_fit_arguments,
    check_networks,
)
from drake_teleop.mappings.flow._net import (
    DEFAULT_SCALE_BOUND,
    _flow,
    _flow_inverse,
    _left_jacobian_coeffs,
    _mlp,
    _skew,
)
from drake_teleop.mappings.poses import Poses, check_fit_data


@register_mapping
class FlowMapping(Mapping):
    """Real NVP position flow plus orientation network (paper Section V).

    Build one with :meth:`fit`, or load a saved one with ``load_mapping``.

    Args:
        dim: workspace dimension D (2 or 3).
        couplings: per coupling layer, the ``(W, b)`` pairs of its MLP (input D-1, output
            ``(s, t)``).
        orientation: the ``(W, b)`` pairs of the orientation network (input D, output 1 in
            2D (the z part of ``r``), 3 in 3D).
        center: (D,) centre ``c`` of the local data used to normalise positions.
        spread: scalar ``sigma``: positions enter the networks as ``(x - c) / sigma``.
        offset: (D,) added to the output: ``phi_x(x) = sigma f((x - c)/sigma) + c + offset``.
        alpha: the fitted Jacobian scale of the penalty ``|J - alpha I|``.
        scale_bound: ``S`` in ``s = S tanh(. / S)``.
    """

    kind = "flow"

    def __init__(
        self,
        dim,
        couplings,
        orientation,
        center,
        spread,
        offset,
        alpha=1.0,
        scale_bound=DEFAULT_SCALE_BOUND,
        *,
        fit_report: FitReport | None = None,
    ):
        super().__init__(dim, fit_report)
        self._couplings = [
            [(np.ascontiguousarray(W, float), np.ascontiguousarray(b, float)) for W, b in layers]
            for layers in couplings
        ]
        self._orientation = [
            (np.ascontiguousarray(W, float), np.ascontiguousarray(b, float)) for W, b in orientation
        ]
        self._center = np.asarray(center, float).reshape(dim)
        self._spread = float(spread)
        self._offset = np.asarray(offset, float).reshape(dim)
        self._alpha = float(alpha)
        self._S = float(scale_bound)
        check_networks(self)
        self._packed = _kernels.pack(self._couplings + [self._orientation])

    # ----- evaluation (NumPy) -----
    def _normalise(self, p):
        return (p - self._center) / self._spread

    #: Batches up to this size use the compiled per-point loops (no per-array-op overhead);
    #: larger ones the vectorised NumPy ops, which are faster per point there.
    compiled_batch_limit = 64

    # The compiled kernels take C-contiguous float64 arrays only, so each compiles once.
    def _nb_flow(self, xn, tangent=None):
        M, D = xn.shape
        if M > self.compiled_batch_limit:
            if tangent is None:
                return _flow(np, self._couplings, self._S, xn), None
            return _flow(np, self._couplings, self._S, xn, tangent=tangent)
        T = np.zeros((M, D, 0)) if tangent is None else np.ascontiguousarray(tangent, float)
        Y = np.empty((M, D))
        TY = np.empty((M, D, T.shape[2]))
        flat, wo, bo, nin, nout, lstart, maxw = self._packed
        _kernels.flow_forward(
            flat,
            wo,
            bo,
            nin,
            nout,
            lstart,
            len(self._couplings),
            self._S,
            maxw,
            np.ascontiguousarray(xn, float),
            T,
            Y,
            TY,
        )
        return Y, TY

    def _nb_flow_inverse(self, y):
        if len(y) > self.compiled_batch_limit:
            return _flow_inverse(np, self._couplings, self._S, y)
        X = np.empty(y.shape)
        flat, wo, bo, nin, nout, lstart, maxw = self._packed
        _kernels.flow_inverse(
            flat,
            wo,
            bo,
            nin,
            nout,
            lstart,
            len(self._couplings),
            self._S,
            maxw,
            np.ascontiguousarray(y, float),
            X,
        )
        return X

    def _rotvec(self, xn, tangent=None):
        """``rho = pi/2 r`` as (M, 3) (and d rho / d x_n (M, 3, k) for a tangent (M, D, k))."""
        M, D = xn.shape
        if M > self.compiled_batch_limit:
            R, TR = _mlp(np, self._orientation, xn, tangent)
            k = 0 if tangent is None else tangent.shape[2]
        else:
            T = np.zeros((M, D, 0)) if tangent is None else np.ascontiguousarray(tangent, float)
            k = T.shape[2]
            n_out = 1 if D == 2 else 3
            R = np.empty((M, n_out))
            TR = np.empty((M, n_out, k))
            flat, wo, bo, nin, nout, lstart, maxw = self._packed
            K = len(self._couplings)
            _kernels.mlp_batch(
                flat,
                wo,
                bo,
                nin,
                nout,
                lstart[K],
                lstart[K + 1],
                maxw,
                np.ascontiguousarray(xn, float),
                T,
                R,
                TR,
            )
        half_pi = 0.5 * np.pi
        if D == 2:
            rho = np.zeros((M, 3))
            rho[:, 2] = half_pi * R[:, 0]
            if tangent is None:
                return rho, None
            dR = np.zeros((M, 3, k))
            dR[:, 2, :] = half_pi * TR[:, 0, :]
            return rho, dR
        return half_pi * R, None if tangent is None else half_pi * TR

    def _pose(self, p):
        xn = self._normalise(p)
        y, _ = self._nb_flow(xn)
        rho, _ = self._rotvec(xn)
        return y * self._spread + self._center + self._offset, quat.exp(rho)

    def _inverse_pose(self, p2):
        y = (p2 - self._center - self._offset) / self._spread
        xn = self._nb_flow_inverse(y)
        rho, _ = self._rotvec(xn)
        return xn * self._spread + self._center, quat.exp(rho)

    def _angular_map(self, rho, drho):
        """``W`` (or ``W v``): from ``d rho`` (M, 3, k) to the angular velocity of g."""
        if self._dim == 2:
            # About a fixed axis the angular velocity is just d(2 rho)/dt.
            return 2.0 * drho
        # w_g = 2 vec(dg/dt conj g) for g = exp(rho) is the world-frame angular velocity of
        # the rotation vector 2 rho: J_left(2 rho) d(2 rho)/dt.
        th = 2.0 * np.linalg.norm(rho, axis=1)
        ca, cb = _left_jacobian_coeffs(th)
        K = _skew(2.0 * rho)
        JL = np.eye(3) + ca[:, None, None] * K + cb[:, None, None] * (K @ K)
        return 2.0 * JL @ drho

    def _derivatives(self, p):
        xn = self._normalise(p)
        M, D = p.shape
        eye = np.repeat(np.eye(D)[None], M, 0)
        y, J = self._nb_flow(xn, eye)
        rho, drho = self._rotvec(xn, eye / self._spread)
        W = self._angular_map(rho, drho)
        return y * self._spread + self._center + self._offset, quat.exp(rho), J, W

    def _forward_velocity(self, p, v, w):
        xn = self._normalise(p)
        # v enters the networks as d x_n / dt = v / sigma; the flow's output is scaled back.
        _, Jv = self._nb_flow(xn, v[:, :, None])
        rho, drho = self._rotvec(xn, v[:, :, None] / self._spread)
        Wv = self._angular_map(rho, drho)[:, :, 0]
        return Jv[:, :, 0], quat.rotate(quat.exp(rho), w) + Wv

    def _forward_pose_and_velocity(self, p, q, v, w):
        # One pass of each network carries the value and the tangent v (the pose is the
        # same floats as _pose's: the tangent does not enter the value's arithmetic).
        xn = self._normalise(p)
        y, Jv = self._nb_flow(xn, v[:, :, None])
        rho, drho = self._rotvec(xn, v[:, :, None] / self._spread)
        g = quat.exp(rho)
        Wv = self._angular_map(rho, drho)[:, :, 0]
        p2 = y * self._spread + self._center + self._offset
        return p2, quat.multiply(g, q), Jv[:, :, 0], quat.rotate(g, w) + Wv

    def _backward_pose_and_velocity(self, p2, q2, v2, w2):
        return self._shared_backward_pose_and_velocity(p2, q2, v2, w2)

    # ----- persistence -----
    def _arrays(self):
        out = {}
        for k, layers in enumerate(self._couplings):
            for j, (W, b) in enumerate(layers):
                out[f"c{k}_W{j}"] = W
                out[f"c{k}_b{j}"] = b
        for j, (W, b) in enumerate(self._orientation):
            out[f"o_W{j}"] = W
            out[f"o_b{j}"] = b
        out["center"] = self._center
        out["offset"] = self._offset
        return out

    def _config(self):
        return {
            "coupling_layers": len(self._couplings),
            "coupling_depth": len(self._couplings[0]),
            "orientation_depth": len(self._orientation),
            "spread": self._spread,
            "alpha": self._alpha,
            "scale_bound": self._S,
        }

    @classmethod
    def _from_saved(cls, dim, config, arrays, fit_report):
        try:
            K = int(config["coupling_layers"])
            depths = [int(config["coupling_depth"])] * K
            od = int(config["orientation_depth"])
            couplings = [
                [(arrays[f"c{k}_W{j}"], arrays[f"c{k}_b{j}"]) for j in range(depths[k])]
                for k in range(K)
            ]
            orientation = [(arrays[f"o_W{j}"], arrays[f"o_b{j}"]) for j in range(od)]
            return cls(
                dim,
                couplings,
                orientation,
                arrays["center"],
                float(config["spread"]),
                arrays["offset"],
                float(config["alpha"]),
                float(config["scale_bound"]),
                fit_report=fit_report,
            )
        except KeyError as e:
            raise MappingFileError(f"flow mapping file lacks {e}") from e
        except ValueError as e:
            if isinstance(e, MappingFileError):
                raise
            raise MappingFileError(f"flow mapping data is malformed: {e}") from e

    # ----- fitting -----
    @classmethod
    def fit(
        cls,
        local: Poses,
        remote: Poses,
        coupling_layers: int = 4,
        hidden_units: int = 24,
        lambdas=(0.002, 0.01, 0.3),
        jacobian_samples: int = 200,
        position_tolerance: float = 1e-3,
        orientation_tolerance: float = 0.025,
        max_seconds: float = 120.0,
        max_steps: int | None = None,
        seed: int = 0,
        progress: bool = True,
        coupling_hidden_layers: int = 2,
        orientation_hidden_layers: int = 4,
        orientation_units: int = 24,
        scale_bound: float = DEFAULT_SCALE_BOUND,
        learning_rate: float = 1e-2,
        polish: bool = True,
        callback=None,
        initial: FlowMapping | None = None,
    ) -> FlowMapping:
        """Train the flow and orientation networks on corresponding poses.

        Args:
            local, remote: corresponding poses ``A`` and ``B``.
            coupling_layers: number ``K`` of affine coupling layers.
            hidden_units: width of the hidden layers of each coupling MLP.
            lambdas: ``(lambda1, lambda2, lambda3)``: Jacobian penalty, identity prior of the
                orientation, L2 on the orientation weights (applied to their mean square).
            jacobian_samples: ``N1``, samples ``x_s ~ N(mu_A, 3 Sigma_A)`` per step.
            position_tolerance: stop when the mean position error is below this (m).
            orientation_tolerance: ... and the mean full rotation angle error below this (rad).
            max_seconds: give up after this long (``converged=False`` and a warning): a
                wall-clock safety net, so whether it is hit depends on the machine's load.
                It covers the whole call (a process's first fit spends ~4 s importing
                torch and its optimiser) and is kept within 10 % plus one step; spent
                before training starts, it returns the starting point (the identity flow,
                or ``initial``).
            max_steps: give up after this many training steps (``converged=False`` and a
                warning), or ``None`` for no limit. A step is one pass of the Adam loop (one
                update of whichever networks are still training) or one outer iteration of
                a Levenberg-Marquardt polish (one residual Jacobian and up to 8 damped
                solves; measured, one costs as much as 50-300 Adam steps);
                ``fit_report.iterations`` is their sum, ``fit_report.extra`` has
                ``adam_steps`` and ``lm_iterations``. Training is deterministic for a seed,
                so unlike ``max_seconds`` this budget gives the same mapping on any load.
            seed: seeds initialisation and sampling; a seed gives the same mapping.
            progress: show a tqdm progress bar with the current errors.
            coupling_hidden_layers: hidden layers of each coupling MLP.
            orientation_hidden_layers, orientation_units: the orientation network (paper: 4 x 24).
            scale_bound: ``S`` bounding each log-scale ``s``.
            learning_rate: initial Adam learning rate.
            polish: run the Levenberg-Marquardt polish of the position flow.
            callback: called as ``callback(step, position_error, orientation_error)`` at
                every check; it may raise ``KeyboardInterrupt`` to stop.
            initial: fine-tune this mapping instead of starting from the identity: its
                weights, its Jacobian scale and its normalisation (centre, spread, offset)
                are the starting point (the online re-fit after an object moved). Its
                architecture must match the other arguments.

        Returns:
            The best mapping found; its ``fit_report`` says whether it converged. Ctrl-C
            (``KeyboardInterrupt``) returns the best mapping so far, not converged.
        """
        # The budget covers the whole call: the checks, torch's import, the training and
        # the report (_budget).
        t0 = time.perf_counter()
        data = check_fit_data(local, remote)
        local, remote = data.local, data.remote
        check_fit_arguments(
            local,
            remote,
            coupling_layers=coupling_layers,
            hidden_units=hidden_units,
            lambdas=lambdas,
            jacobian_samples=jacobian_samples,
            position_tolerance=position_tolerance,
            orientation_tolerance=orientation_tolerance,
            max_seconds=max_seconds,
            max_steps=max_steps,
            coupling_hidden_layers=coupling_hidden_layers,
            orientation_hidden_layers=orientation_hidden_layers,
            orientation_units=orientation_units,
            scale_bound=scale_bound,
            learning_rate=learning_rate,
            initial=initial,
            flow_class=FlowMapping,
        )
        options = dict(
            coupling_layers=coupling_layers,
            hidden_units=hidden_units,
            lambdas=tuple(float(x) for x in lambdas),
            jacobian_samples=jacobian_samples,
            position_tolerance=position_tolerance,
            orientation_tolerance=orientation_tolerance,
            max_seconds=max_seconds,
            max_steps=None if max_steps is None else int(max_steps),
            seed=seed,
            progress=progress,
            coupling_hidden_layers=coupling_hidden_layers,
            orientation_hidden_layers=orientation_hidden_layers,
            orientation_units=orientation_units,
            scale_bound=scale_bound,
            learning_rate=learning_rate,
            polish=polish,
            callback=callback,
            initial=initial,
        )
        # The training imports torch (which loading or evaluating never needs) in a thread
        # waited for until the deadline; None: the budget ran out first.
        train = _budget.trainer(
            t0 + max_seconds,
            lambda: _budget.starting_point(cls, local, remote, options).forward(
                local.positions, local.quaternions
            ),
        )
        if train is None:
            mapping = _budget.out_of_time(cls, local, remote, t0, options)
        else:
            mapping = train(cls, local, remote, **options, t0=t0)
        mapping.fit_report.merged_points = data.merged
        return mapping


#: Version of the training code (``_train``): bump it whenever a change there can
#: change the mapping training returns, so that caches keyed on it retrain.
TRAINING_VERSION = 1

__all__ = ["TRAINING_VERSION", "FlowMapping"]
