"""The valves' friction-like resisting torque, applied through their actuators."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, Multiplexer

from drake_teleop.world.valve_model import (
    ValveHandles,
    ValveParams,
)


class ValveFriction(LeafSystem):
    """Smooth Coulomb plus viscous friction on one or more valve joints; also reports the
    valve angles.

    ``tau_i = -tau_c tanh(omega_i / omega_s) - b_v omega_i`` with ``tau_c``
    (``friction_torque``), ``omega_s`` (``friction_speed``) and ``b_v`` (``viscous``) from
    each valve's :class:`~drake_teleop.world.valve_model.ValveParams`. The joint's own damping is in
    the model, not here. Drake applies actuation explicitly (from the state at the start of
    a step), so the law's slope at rest, ``tau_c / omega_s + b_v``, must stay below
    ``I / time_step`` (I the valve's inertia about its axis) or the free valve chatters;
    pass ``time_step`` to have that checked.

    One system serves all the valves of a world (:func:`add_valve_friction` wires them
    through Drake's C++ multiplexer and demultiplexer): the law runs every 1 ms step, and
    each Python output evaluation costs several microseconds whatever it computes.

    .. pydrake_system::

        name: ValveFriction
        input_ports:
        - valve_state
        output_ports:
        - actuation
        - angle

    Ports:
        valve_state (2n): ``[angle_1, rate_1, ..., angle_n, rate_n]``; for one valve,
            ``plant.get_state_output_port(valve_instance)``.
        actuation (n): the friction torques (N m), valve by valve.
        angle (n): the valve angles (rad), for logging.

    Args:
        params: the valve's parameters, or one per valve.
        time_step: the plant's discrete step (s); if given, the stability bound is checked.

    Raises:
        ValueError: bad parameters, no valve, or friction too stiff for ``time_step``.
    """

    def __init__(self, params, *, time_step: float | None = None):
        super().__init__()
        plist = [params] if isinstance(params, ValveParams) else list(params)
        if not plist:
            raise ValueError("ValveFriction needs at least one valve's parameters")
        for p in plist:
            p.validate()
        self._tau_c = np.array([p.friction_torque for p in plist], dtype=float)
        self._omega_s = np.array([p.friction_speed for p in plist], dtype=float)
        self._b_v = np.array([p.viscous for p in plist], dtype=float)
        if time_step is not None:
            if not np.isfinite(time_step) or time_step < 0:
                raise ValueError(f"time_step must be finite and >= 0, got {time_step}")
            for i, p in enumerate(plist):
                slope = self._tau_c[i] / self._omega_s[i] + self._b_v[i]
                inertia = p.axis_inertia()
                if time_step > 0 and slope * time_step >= inertia:
                    raise ValueError(
                        f"valve friction too stiff for a {time_step} s step: tau_c/omega_s + "
                        f"viscous = {slope:.3g} N m s/rad needs < I/time_step = "
                        f"{inertia / time_step:.3g}; raise friction_speed or rotor_inertia"
                    )
        n = len(plist)
        self._n = n
        self._state_in = self.DeclareVectorInputPort("valve_state", 2 * n)
        ticket = {self._state_in.ticket()}
        self.DeclareVectorOutputPort(
            "actuation", BasicVector(n), self._calc_actuation, prerequisites_of_calc=ticket
        )
        self.DeclareVectorOutputPort(
            "angle", BasicVector(n), self._calc_angle, prerequisites_of_calc=ticket
        )

    @property
    def num_valves(self) -> int:
        return self._n

    def torque(self, omega):
        """The friction torques (N m) at angular rates ``omega`` (rad/s; one per valve, or
        a scalar for a single valve)."""
        omega = np.asarray(omega, dtype=float)
        tau = np.empty(np.broadcast_shapes(omega.shape, self._tau_c.shape))
        self._torque_into(omega, tau)
        return float(tau[0]) if omega.ndim == 0 and self._n == 1 else tau

    def _torque_into(self, omega, tau) -> None:
        """``tau = -tau_c tanh(omega / omega_s) - b_v omega``, written into ``tau`` (the
        output vector itself at 1 kHz: no temporaries beyond one)."""
        np.divide(omega, self._omega_s, out=tau)
        np.tanh(tau, out=tau)
        np.multiply(-self._tau_c, tau, out=tau)
        tau -= self._b_v * omega

    def _calc_actuation(self, context, output) -> None:
        self._torque_into(self._state_in.Eval(context)[1::2], output.get_mutable_value())

    def _calc_angle(self, context, output) -> None:
        output.SetFromVector(self._state_in.Eval(context)[0::2])


def add_valve_friction(builder: DiagramBuilder, plant, valves) -> ValveFriction:
    """Adds one :class:`ValveFriction` for ``valves`` (one or a list of
    :class:`~drake_teleop.world.valve_model.ValveHandles` of ``plant``) and wires it: each valve's
    state in, its torque out to its actuation port.

    One valve: the system is named ``"<model instance name>_friction"`` and takes the
    instance's state port directly. Several: ``"<plant name>_valve_friction"``, fed by a
    ``Multiplexer`` of the valves' states and feeding a ``Demultiplexer`` (both Drake C++
    systems, named ``..._states`` and ``..._torques``). Its ``angle`` output holds the
    valve angles, in the order given.
    """
    handles = [valves] if isinstance(valves, ValveHandles) else list(valves)
    friction = builder.AddSystem(
        ValveFriction([v.params for v in handles], time_step=plant.time_step())
    )
    if len(handles) == 1:
        name = plant.GetModelInstanceName(handles[0].instance).replace("::", "_")
        friction.set_name(f"{name}_friction")
        builder.Connect(
            plant.get_state_output_port(handles[0].instance),
            friction.GetInputPort("valve_state"),
        )
        builder.Connect(
            friction.GetOutputPort("actuation"),
            plant.get_actuation_input_port(handles[0].instance),
        )
        return friction
    name = f"{plant.get_name()}_valve_friction"
    friction.set_name(name)
    mux = builder.AddNamedSystem(f"{name}_states", Multiplexer([2] * len(handles)))
    demux = builder.AddNamedSystem(f"{name}_torques", Demultiplexer(len(handles), 1))
    for i, v in enumerate(handles):
        builder.Connect(plant.get_state_output_port(v.instance), mux.get_input_port(i))
        builder.Connect(demux.get_output_port(i), plant.get_actuation_input_port(v.instance))
    builder.Connect(mux.get_output_port(), friction.GetInputPort("valve_state"))
    builder.Connect(friction.GetOutputPort("actuation"), demux.get_input_port())
    return friction
