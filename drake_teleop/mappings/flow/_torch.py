"""A :class:`~drake_teleop.mappings.flow.mapping.FlowMapping`'s networks under torch (imports
torch): its weights as tensors, to fine-tune from (``_train``) and to hold the
compiled evaluation to autograd (tests)."""

from __future__ import annotations

import torch

from drake_teleop.mappings.flow._net import (
    _flow,
    _mlp,
)


def torch_parameters(m):
    """The weights as float64 torch tensors: ``(couplings, orientation)`` lists of
    ``(W, b)``, for checking the NumPy path against autograd."""

    def t(a):
        return torch.tensor(a, dtype=torch.float64)

    return (
        [[(t(W), t(b)) for W, b in layers] for layers in m._couplings],
        [(t(W), t(b)) for W, b in m._orientation],
    )


def torch_forward(m, p, with_jac=False):
    """``phi_x`` (and ``J``) evaluated with torch ops on a torch (M, D) tensor."""
    cp, _ = torch_parameters(m)
    c = torch.tensor(m._center)
    xn = (p - c) / m._spread
    out = _flow(torch, cp, m._S, xn, with_jac)
    off = c + torch.tensor(m._offset)
    if with_jac:
        return out[0] * m._spread + off, out[1]
    return out * m._spread + off


def torch_rotvec(m, p):
    """``r(x)`` (the network output, (M, 1) in 2D) with torch ops."""
    _, op = torch_parameters(m)
    xn = (p - torch.tensor(m._center)) / m._spread
    return _mlp(torch, op, xn)[0]
