"""The valve's friction-like resisting torque, applied through the valve's actuator."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from drake_teleop.models import ValveHandles, ValveParams


class ValveFriction(LeafSystem):
    """Smooth Coulomb plus viscous friction on a valve joint; also reports the valve angle.

    ``tau = -tau_c * tanh(omega / omega_s) - b_v * omega`` with ``tau_c``
    (``friction_torque``), ``omega_s`` (``friction_speed``) and ``b_v`` (``viscous``) from
    :class:`~drake_teleop.models.ValveParams`. The joint's own damping is in the model, not
    here. Drake applies actuation explicitly (from the state at the start of a step), so
    the law's slope at rest, ``tau_c / omega_s + b_v``, must stay below
    ``I / time_step`` (I the valve's inertia about its axis) or the free valve chatters;
    pass ``time_step`` to have that checked.

    .. pydrake_system::

        name: ValveFriction
        input_ports:
        - valve_state
        output_ports:
        - actuation
        - angle

    Ports:
        valve_state (2): ``[angle, angular rate]`` from
            ``plant.get_state_output_port(valve_instance)``.
        actuation (1): the friction torque (N m) for
            ``plant.get_actuation_input_port(valve_instance)``.
        angle (1): the valve angle (rad), for logging.

    Args:
        params: the valve's parameters.
        time_step: the plant's discrete step (s); if given, the stability bound is checked.

    Raises:
        ValueError: bad parameters, or friction too stiff for ``time_step``.
    """

    def __init__(self, params: ValveParams, *, time_step: float | None = None):
        super().__init__()
        params.validate()
        self._tau_c = float(params.friction_torque)
        self._omega_s = float(params.friction_speed)
        self._b_v = float(params.viscous)
        if time_step is not None:
            if not np.isfinite(time_step) or time_step < 0:
                raise ValueError(f"time_step must be finite and >= 0, got {time_step}")
            slope = self._tau_c / self._omega_s + self._b_v
            inertia = params.axis_inertia()
            if time_step > 0 and slope * time_step >= inertia:
                raise ValueError(
                    f"valve friction too stiff for a {time_step} s step: tau_c/omega_s + viscous"
                    f" = {slope:.3g} N m s/rad needs < I/time_step = {inertia / time_step:.3g}; "
                    "raise friction_speed or rotor_inertia"
                )
        self._state_in = self.DeclareVectorInputPort("valve_state", 2)
        ticket = {self._state_in.ticket()}
        self.DeclareVectorOutputPort(
            "actuation", BasicVector(1), self._calc_actuation, prerequisites_of_calc=ticket
        )
        self.DeclareVectorOutputPort(
            "angle", BasicVector(1), self._calc_angle, prerequisites_of_calc=ticket
        )

    def torque(self, omega: float) -> float:
        """The friction torque (N m) at angular rate ``omega`` (rad/s)."""
        return -self._tau_c * np.tanh(omega / self._omega_s) - self._b_v * omega

    def _calc_actuation(self, context, output) -> None:
        output.SetAtIndex(0, self.torque(self._state_in.Eval(context)[1]))

    def _calc_angle(self, context, output) -> None:
        output.SetAtIndex(0, self._state_in.Eval(context)[0])


def add_valve_friction(builder: DiagramBuilder, plant, valve: ValveHandles) -> ValveFriction:
    """Adds a :class:`ValveFriction` for ``valve`` and wires it: state in, actuation out.

    The system is named ``"<model instance name>_friction"``; its ``angle`` output is the
    valve angle to log.
    """
    friction = builder.AddSystem(ValveFriction(valve.params, time_step=plant.time_step()))
    friction.set_name(f"{plant.GetModelInstanceName(valve.instance).replace('::', '_')}_friction")
    builder.Connect(
        plant.get_state_output_port(valve.instance), friction.GetInputPort("valve_state")
    )
    builder.Connect(
        friction.GetOutputPort("actuation"),
        plant.get_actuation_input_port(valve.instance),
    )
    return friction
