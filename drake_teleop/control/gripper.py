"""PD control of a parallel gripper's two fingers from a width command."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer, Saturation


class GripperController(Diagram):
    """Drives both fingers of a parallel gripper to half the commanded width each.

    Each finger gets ``f_i = kp (w_cmd / 2 - q_i) - kd dq_i``, clipped to
    ``[-force_limit, force_limit]``; the command is clipped to ``[0, max_width]`` first.
    Finger positions are the two prismatic joints' positions (opening positive), so the
    width is ``q_1 + q_2``.

    Built from Drake's C++ primitives (a saturation of the command, one matrix gain on
    ``[q_1, q_2, dq_1, dq_2, w_cmd]``, a saturation of the forces, a gain for the width):
    this runs every 1 ms step on both robots, and a Python LeafSystem's output costs several
    microseconds more per evaluation (BENCHMARKS.md, "Measurements behind design choices").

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
        kp, kd, fmax = float(kp), float(kd), float(force_limit)
        builder = DiagramBuilder()
        command = builder.AddNamedSystem("command_limit", Saturation([0.0], [float(max_width)]))
        mux = builder.AddNamedSystem("state_and_command", Multiplexer([4, 1]))
        # f_i = -kp q_i - kd dq_i + (kp / 2) w.
        pd = builder.AddNamedSystem(
            "finger_pd",
            MatrixGain(
                np.array(
                    [
                        [-kp, 0.0, -kd, 0.0, 0.5 * kp],
                        [0.0, -kp, 0.0, -kd, 0.5 * kp],
                    ]
                )
            ),
        )
        force = builder.AddNamedSystem("force_limit", Saturation([-fmax] * 2, [fmax] * 2))
        width = builder.AddNamedSystem("width", MatrixGain(np.array([[1.0, 1.0, 0.0, 0.0]])))
        builder.Connect(command.get_output_port(), mux.get_input_port(1))
        builder.Connect(mux.get_output_port(), pd.get_input_port())
        builder.Connect(pd.get_output_port(), force.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "hand_state")
        builder.ConnectInput("hand_state", width.get_input_port())
        builder.ExportInput(command.get_input_port(), "width_command")
        builder.ExportOutput(force.get_output_port(), "actuation")
        builder.ExportOutput(width.get_output_port(), "width")
        builder.BuildInto(self)
