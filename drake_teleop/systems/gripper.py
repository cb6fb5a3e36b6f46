"""PD control of a parallel gripper's two fingers from a width command."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class GripperController(LeafSystem):
    """Drives both fingers of a parallel gripper to half the commanded width each.

    Each finger gets ``f_i = kp (w_cmd / 2 - q_i) - kd dq_i``, clipped to
    ``[-force_limit, force_limit]``; the command is clipped to ``[0, max_width]`` first.
    Finger positions are the two prismatic joints' positions (opening positive), so the
    width is ``q_1 + q_2``.

    .. pydrake_system::

        name: GripperController
        input_ports:
        - hand_state
        - width_command
        output_ports:
        - actuation
        - width

    Ports:
        hand_state (4): ``[q_1, q_2, dq_1, dq_2]`` from
            ``plant.get_state_output_port(hand_instance)``.
        width_command (1): desired opening in metres.
        actuation (2): finger forces (N) for ``plant.get_actuation_input_port(hand)``.
        width (1): measured opening ``q_1 + q_2``; depends on ``hand_state`` only.

    Args:
        kp: finger stiffness (N/m).
        kd: finger damping (N s/m).
        force_limit: the hand's per-finger force limit (N).
        max_width: largest opening (m); the Panda hand's is 0.08.
    """

    def __init__(
        self,
        *,
        kp: float = 200.0,
        kd: float = 5.0,
        force_limit: float = 70.0,
        max_width: float = 0.08,
    ):
        super().__init__()
        for name, v in (
            ("kp", kp),
            ("kd", kd),
            ("force_limit", force_limit),
            ("max_width", max_width),
        ):
            if not np.isfinite(v) or v < 0 or (name in ("force_limit", "max_width") and v == 0):
                raise ValueError(f"GripperController {name} must be finite and positive, got {v}")
        self._kp, self._kd = float(kp), float(kd)
        self._fmax = float(force_limit)
        self._wmax = float(max_width)
        self._state_in = self.DeclareVectorInputPort("hand_state", 4)
        self._cmd_in = self.DeclareVectorInputPort("width_command", 1)
        self.DeclareVectorOutputPort(
            "actuation",
            BasicVector(2),
            self._calc_actuation,
            prerequisites_of_calc={self._state_in.ticket(), self._cmd_in.ticket()},
        )
        self.DeclareVectorOutputPort(
            "width",
            BasicVector(1),
            self._calc_width,
            prerequisites_of_calc={self._state_in.ticket()},
        )

    def _calc_actuation(self, context, output) -> None:
        q1, q2, v1, v2 = self._state_in.Eval(context).tolist()
        half = 0.5 * min(max(float(self._cmd_in.Eval(context)[0]), 0.0), self._wmax)
        fmax = self._fmax
        f1 = self._kp * (half - q1) - self._kd * v1
        f2 = self._kp * (half - q2) - self._kd * v2
        output.SetFromVector(np.array([min(max(f1, -fmax), fmax), min(max(f2, -fmax), fmax)]))

    def _calc_width(self, context, output) -> None:
        x = self._state_in.Eval(context)
        output.SetAtIndex(0, x[0] + x[1])
