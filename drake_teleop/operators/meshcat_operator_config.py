"""Config of the person-in-the-loop operator (:class:`~.meshcat_operator.MeshcatOperator`).

Plain dataclasses, loadable with ``pydrake.common.yaml.yaml_load_typed``.
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np

from drake_teleop.operators.scripted_config import OperatorParams


@dataclass
class KeyBindings:
    """Keyboard keys of the page (JavaScript ``KeyboardEvent.code`` names).

    Each slider gets a decrease and an increase key (Meshcat moves the slider one step
    per key press); the buttons get one key each. The page must have the focus.

    Attributes:
        x, y, z, roll, pitch, yaw, gripper: ``[decrease, increase]`` keys.
        stop: the Stop button's key.
        reset: the "Reset hand" button's key (hand target back to the start pose).
    """

    x: list[str] = field(default_factory=lambda: ["KeyS", "KeyW"])
    y: list[str] = field(default_factory=lambda: ["KeyD", "KeyA"])
    z: list[str] = field(default_factory=lambda: ["KeyF", "KeyR"])
    roll: list[str] = field(default_factory=lambda: ["KeyJ", "KeyL"])
    pitch: list[str] = field(default_factory=lambda: ["KeyK", "KeyI"])
    yaw: list[str] = field(default_factory=lambda: ["KeyU", "KeyO"])
    gripper: list[str] = field(default_factory=lambda: ["KeyZ", "KeyX"])
    stop: str = "Escape"
    reset: str = "KeyH"


@dataclass
class MeshcatOperatorConfig:
    """The person's hand: the page's controls and the spring they feel through.

    Attributes:
        hand: the arm impedance between the hand target and the end effector (the same
            spring-damper law and saturation as the scripted operator's).
        position_range: the position sliders span the start pose +- this (m).
        angle_range_deg: the roll/pitch/yaw sliders span the start +- this (degrees).
        position_step: position slider step (m) (one key press).
        angle_step_deg: angle slider step (degrees).
        gripper_step: gripper slider step (m).
        update_period: how often the controls are read (s); a fraction of the 10 ms
            reference period, so that reading adds little to the input latency.
        draw_period: how often the ghost hand, the force arrow and the readouts are
            redrawn (s).
        force_arrow_scale: arrow length per newton (m/N).
        gamepad_speed: hand target speed at full stick deflection (m/s).
        gamepad_deadzone: stick deflections below this are ignored.
        keys: the keyboard bindings.
    """

    hand: OperatorParams = field(default_factory=OperatorParams)
    position_range: float = 0.3
    angle_range_deg: float = 90.0
    position_step: float = 0.001
    angle_step_deg: float = 1.0
    gripper_step: float = 0.002
    update_period: float = 0.002
    draw_period: float = 0.1
    force_arrow_scale: float = 0.02
    gamepad_speed: float = 0.15
    gamepad_deadzone: float = 0.15
    keys: KeyBindings = field(default_factory=KeyBindings)

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first bad field."""
        self.hand.validate()
        for name in (
            "position_range",
            "angle_range_deg",
            "position_step",
            "angle_step_deg",
            "gripper_step",
            "update_period",
            "draw_period",
            "force_arrow_scale",
            "gamepad_speed",
        ):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"operator control {name} must be > 0, got {v!r}")
        if not 0 <= self.gamepad_deadzone < 1:
            raise ValueError(f"gamepad_deadzone must be in [0, 1), got {self.gamepad_deadzone}")
        for name in ("x", "y", "z", "roll", "pitch", "yaw", "gripper"):
            pair = getattr(self.keys, name)
            if len(pair) != 2:
                raise ValueError(f"keys.{name} must be [decrease, increase], got {pair}")


__all__ = ["KeyBindings", "MeshcatOperatorConfig"]
