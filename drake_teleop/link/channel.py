"""A packet network between the two sides: delay, jitter, loss (independent or bursty)
and outages, seeded and deterministic, all of it in the context."""

# No `from __future__ import annotations` needed; plain types only.

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

# Discrete state layout: a header, the receiver's packet, then a ring of in-flight slots.
_NEXT, _BAD, _SENT, _LOST, _GAP, _SEND, _ARRIVAL = range(7)
_HEADER = 7
#: A packet due within this of a time counts as arrived then (an arrival at a step time
#: computed as ``send + delay`` must not miss that step by a rounding error).
_EPS = 1e-9


def _deliver(x: np.ndarray, slots: np.ndarray, n: int, t: float) -> None:
    """Hands the receiver (in ``x``) every slot that has arrived by ``t``, in arrival order,
    keeping the newest by send time; frees those slots (send time NaN)."""
    arrived = np.flatnonzero(slots[:, 1] <= t + _EPS)
    for i in arrived[np.argsort(slots[arrived, 1], kind="stable")]:
        send, arrival = slots[i, 0], slots[i, 1]
        if send > x[_SEND]:
            x[_GAP] = max(x[_GAP], arrival - x[_ARRIVAL])
            x[_SEND], x[_ARRIVAL] = send, arrival
            x[_HEADER : _HEADER + n] = slots[i, 2:]
        slots[i, :2] = np.nan


class CommunicationChannel(LeafSystem):
    """A one-way packet link: the sender samples ``input`` every ``period``; the receiver
    outputs the newest packet (by send time) that has arrived.

    Packet ``k`` is sent at ``k period`` (by the periodic event, at ``t = 0`` too)
    carrying the input's value then; it arrives after
    ``delay + jitter u`` (``u ~ U(0, 1)``) or is lost: with probability ``loss``
    independently, or through a Gilbert-Elliott chain when ``burst_length > 1`` (good
    state: nothing lost; bad state: everything lost; stationary loss rate ``loss``, mean
    burst ``burst_length`` packets), and always when sent inside an outage window. The
    draws of packet ``k`` come from ``numpy.random.default_rng([seed, stream, k])``: the
    same seed gives the same run, whatever the step sizes or how often the outputs are
    evaluated. Until the first packet arrives the receiver outputs the input's value at
    initialization (as a hold initialized there would).

    The sender samples in step with a zero-order hold of the same period fed by the
    same signal: with no delay, jitter, loss or outage, ``value`` equals that hold's
    output at every evaluation (the same floats), which is how the ideal channel
    reproduces the diagram without channels exactly.

    The in-flight packets (a ring of ``ceil((delay + jitter) / period) + 2`` slots of
    ``[send time, arrival time, value]``), the receiver's packet, the loss chain's state
    and the counts are discrete state, updated by discrete events like the hold's (so
    that both sample their input at the same point of a time step).

    .. pydrake_system::

        name: CommunicationChannel
        input_ports:
        - input
        output_ports:
        - value
        - latency
        - age

    Ports:
        input (n): the signal to send (e.g. the mapped reference, before its hold).
        value (n): the receiver's newest packet.
        latency (1): that packet's one-way delay (arrival minus send time, s).
        age (1): time since that packet arrived (s): how long the receiver has gone
            without a newer one (a stale-reference detector compares it to a timeout).

    Args:
        size: ``n``.
        period: send period (s).
        delay: fixed one-way delay (s).
        jitter: width of the uniform extra delay (s).
        loss: long-run loss rate in ``[0, 1)``.
        burst_length: mean burst of losses (``1``: independent losses).
        outages: ``(start_s, duration_s)`` windows in which sent packets are lost.
        seed, stream: the random draws' seed; give each channel of a diagram its own
            ``stream``.
        sample_lag: the sender's sample is taken this long after each sample time
            ``k * period`` (s, under half the period) and stamped with that time; a diagram
            cut into halves (``drake_teleop.teleop.split``) needs the input's value to
            arrive from the other half in between. 0 (the default) samples at
            ``k * period``.
    """

    def __init__(
        self,
        size: int,
        period: float,
        *,
        delay: float = 0.0,
        jitter: float = 0.0,
        loss: float = 0.0,
        burst_length: float = 1.0,
        outages: Sequence[tuple[float, float]] = (),
        seed: int = 0,
        stream: int = 0,
        sample_lag: float = 0.0,
    ):
        super().__init__()
        if size < 1 or not period > 0:
            raise ValueError(
                f"CommunicationChannel needs size >= 1 and period > 0, got {size}, {period}"
            )
        if not (delay >= 0 and jitter >= 0 and 0 <= loss < 1 and burst_length >= 1):
            raise ValueError(
                f"bad channel parameters: delay {delay}, jitter {jitter}, loss {loss}, "
                f"burst_length {burst_length}"
            )
        if not 0 <= sample_lag < 0.5 * period:
            raise ValueError(f"sample_lag must be in [0, period / 2), got {sample_lag}")
        self._n, self._T = int(size), float(period)
        self._lag = float(sample_lag)
        self._delay, self._jitter, self._loss = float(delay), float(jitter), float(loss)
        self._burst = float(burst_length)
        if self._burst > 1.0:
            # Gilbert-Elliott: leave the bad state with 1/L (mean burst L), enter it so
            # that the stationary bad fraction p_gb / (p_gb + p_bg) is the loss rate.
            self._p_bg = 1.0 / self._burst
            self._p_gb = self._loss * self._p_bg / (1.0 - self._loss)
            if self._p_gb > 1.0:
                raise ValueError(
                    f"loss {loss} with bursts of {burst_length} needs a good-to-bad "
                    f"probability {self._p_gb:.3g} > 1; shorten the bursts"
                )
        self._outages = [(float(s), float(s) + float(d)) for s, d in outages if d > 0]
        self._seed, self._stream = int(seed), int(stream)
        self._delayed = self._delay > 0 or self._jitter > 0
        # Every packet arrives the instant it is sent (and so is handed over at once).
        self._ideal = not self._delayed and self._loss == 0 and not self._outages

        self._in = self.DeclareVectorInputPort("input", self._n)
        self._slots = int(np.ceil((self._delay + self._jitter) / self._T)) + 2
        x0 = np.full(_HEADER + self._n + self._slots * (2 + self._n), np.nan)
        x0[:_HEADER] = 0.0
        x0[_SEND], x0[_HEADER : _HEADER + self._n] = -np.inf, 0.0
        self._x = self.DeclareDiscreteState(x0)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, self._lag, self._send)
        # What the receiver holds changes only at the events, unless packets arrive in
        # between (a delay): then it depends on time too.
        deps = {self.discrete_state_ticket(self._x)}
        if self._delayed:
            deps.add(self.time_ticket())
        self._value_out = self.DeclareVectorOutputPort(
            "value", BasicVector(self._n), self._calc_value, prerequisites_of_calc=deps
        )
        self._latency_out = self.DeclareVectorOutputPort(
            "latency", BasicVector(1), self._calc_latency, prerequisites_of_calc=deps
        )
        self._age_out = self.DeclareVectorOutputPort(
            "age",
            BasicVector(1),
            self._calc_age,
            prerequisites_of_calc={self.discrete_state_ticket(self._x), self.time_ticket()},
        )

    @property
    def period(self) -> float:
        return self._T

    @property
    def sample_lag(self) -> float:
        return self._lag

    def _split(self, x: np.ndarray):
        """``(header and receiver's packet, slots (C, 2 + n))`` views of a state vector."""
        h = _HEADER + self._n
        return x[:h], x[h:].reshape(self._slots, 2 + self._n)

    def stats(self, context) -> dict:
        """``packets_sent``, ``packets_lost``, ``largest_gap_s`` up to the context's time
        (the gap counts a silence still going on at that time)."""
        x, slots = self._split(np.array(context.get_discrete_state(self._x).get_value()))
        t = context.get_time()
        _deliver(x, slots, self._n, t)
        gap = max(x[_GAP], t - x[_ARRIVAL])
        return {
            "packets_sent": int(x[_SENT]),
            "packets_lost": int(x[_LOST]),
            "largest_gap_s": float(gap),
        }

    def _draws(self, k: int) -> np.ndarray:
        return np.random.default_rng([self._seed, self._stream, k]).random(2)

    def _initialize(self, context, discrete_state):
        # The receiver starts with the value at initialization, counted as arrived then
        # (a stale detector starts fresh), like a hold initialized to its input; packet 0
        # leaves at the periodic event at t = 0, as the hold's first sample does.
        v = discrete_state.get_mutable_vector(self._x).get_mutable_value()
        v[:] = np.nan
        v[:_HEADER] = 0.0
        v[_SEND], v[_ARRIVAL] = -np.inf, context.get_time()
        v[_HEADER : _HEADER + self._n] = self._in.Eval(context)
        return EventStatus.Succeeded()

    def _send(self, context, discrete_state):
        v = discrete_state.get_mutable_vector(self._x).get_mutable_value()
        x, slots = self._split(v)
        t = context.get_time()
        k = int(round((t - self._lag) / self._T))
        if self._lag:
            t = k * self._T  # the sample time, as Drake computes its periodic events
        if k < x[_NEXT]:  # sent already (an event handled twice at one time)
            return EventStatus.DidNothing()
        if self._ideal:
            self._send_ideal(context, x, slots, k, t)
            return EventStatus.Succeeded()
        _deliver(x, slots, self._n, t)
        x[_NEXT] = k + 1
        x[_SENT] += 1
        lost = any(a <= t < b for a, b in self._outages)
        u_loss, u_jitter = self._draws(k) if (self._loss > 0 or self._jitter > 0) else (1.0, 0.0)
        if self._burst > 1.0 and self._loss > 0:
            bad = (u_loss >= self._p_bg) if x[_BAD] else (u_loss < self._p_gb)
            x[_BAD] = float(bad)
            lost = lost or bad
        else:
            lost = lost or u_loss < self._loss
        if lost:
            x[_LOST] += 1
            return EventStatus.Succeeded()
        arrival = t + self._delay + self._jitter * u_jitter
        free = np.flatnonzero(np.isnan(slots[:, 0]))
        i = int(free[0])  # the ring holds every packet that can be in flight at once
        slots[i, 0], slots[i, 1], slots[i, 2:] = t, arrival, self._in.Eval(context)
        if arrival <= t + _EPS:
            _deliver(x, slots, self._n, t)
        return EventStatus.Succeeded()

    def _send_ideal(self, context, x, slots, k, t) -> None:
        """What the general send does for a packet that cannot be lost and arrives at
        once, in the same floats and state, without its slot search (three channels send
        100 times a second)."""
        x[_NEXT] = k + 1
        x[_SENT] += 1
        u = self._in.Eval(context)
        # Slot 0 is the first free one, as every packet before was handed over at once;
        # it keeps the value, as the general path leaves it.
        slots[0, 2:] = u
        arrival = t + self._delay + self._jitter * 0.0
        x[_GAP] = max(x[_GAP], arrival - x[_ARRIVAL])
        x[_SEND], x[_ARRIVAL] = t, arrival
        x[_HEADER : _HEADER + self._n] = u

    def _newest(self, context):
        """``(send, arrival, value)`` of the receiver's newest packet at the context's time."""
        x, slots = self._split(context.get_discrete_state(self._x).get_value())
        best = (x[_SEND], x[_ARRIVAL], x[_HEADER:])
        if self._delayed:
            t = context.get_time()
            for i in np.flatnonzero(slots[:, 1] <= t + _EPS):
                if slots[i, 0] > best[0]:
                    best = (slots[i, 0], slots[i, 1], slots[i, 2:])
        return best

    def _calc_value(self, context, output) -> None:
        output.SetFromVector(self._newest(context)[2])

    def _calc_latency(self, context, output) -> None:
        send, arrival, _ = self._newest(context)
        output.SetAtIndex(0, arrival - send if np.isfinite(send) else 0.0)

    def _calc_age(self, context, output) -> None:
        if self._delayed:
            arrival = self._newest(context)[1]
        else:  # the receiver's packet is the newest (this runs every step)
            arrival = context.get_discrete_state(self._x).get_value()[_ARRIVAL]
        output.SetAtIndex(0, context.get_time() - arrival)


__all__ = ["CommunicationChannel"]
