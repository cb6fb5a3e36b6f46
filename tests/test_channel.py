"""CommunicationChannel on its own: a clock's samples sent through it.

The channel's input is the simulation time, so a delivered value is the send time of
its packet; what should arrive when is recomputed here from the channel's documented
draws (``default_rng([seed, stream, k])``: ``u_loss``, ``u_jitter``) and compared.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, ZeroOrderHold

from drake_teleop.link.channel import CommunicationChannel
from drake_teleop.link.feedback import DelayAwareFeedback

T = 0.01


class _Clock(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort(
            "t", BasicVector(1), lambda c, o: o.SetAtIndex(0, c.get_time())
        )


def _run(duration, log_period=T, **kw):
    """Simulates clock -> channel (and a hold beside it); returns the logs and stats."""
    b = DiagramBuilder()
    clock = b.AddSystem(_Clock())
    ch = b.AddSystem(CommunicationChannel(1, T, **kw))
    zoh = b.AddSystem(ZeroOrderHold(T, 1))
    b.Connect(clock.get_output_port(), ch.GetInputPort("input"))
    b.Connect(clock.get_output_port(), zoh.get_input_port())
    logs = {
        name: LogVectorOutput(port, b, log_period)
        for name, port in (
            ("value", ch.GetOutputPort("value")),
            ("age", ch.GetOutputPort("age")),
            ("latency", ch.GetOutputPort("latency")),
            ("hold", zoh.get_output_port()),
        )
    }
    d = b.Build()
    sim = Simulator(d)
    sim.Initialize()
    sim.AdvanceTo(duration)
    ctx = sim.get_context()
    out = {k: v.FindLog(ctx).data()[0] for k, v in logs.items()}
    out["t"] = logs["value"].FindLog(ctx).sample_times()
    return out, ch.stats(ch.GetMyContextFromRoot(ctx))


def _draws(seed, stream, n):
    return np.array([np.random.default_rng([seed, stream, k]).random(2) for k in range(n)])


def test_ideal_channel_is_the_hold():
    out, stats = _run(0.5, log_period=0.001)
    np.testing.assert_array_equal(out["value"], out["hold"])
    assert stats["packets_lost"] == 0 and stats["packets_sent"] == 50


def test_ideal_channel_shortcut_keeps_the_general_sends_state():
    # An ideal channel hands each packet over without the in-flight slots' search; its
    # whole state (counts, receiver, the slot it leaves behind) must be the general
    # send's, as must its outputs (here with the general path forced).
    states = []
    for shortcut in (True, False):
        b = DiagramBuilder()
        clock = b.AddSystem(_Clock())
        ch = b.AddSystem(CommunicationChannel(1, T, sample_lag=1e-6))
        ch._ideal = shortcut
        b.Connect(clock.get_output_port(), ch.GetInputPort("input"))
        sim = Simulator(b.Build())
        sim.AdvanceTo(0.255)
        ctx = ch.GetMyContextFromRoot(sim.get_context())
        states.append(
            (
                ctx.get_discrete_state(0).CopyToVector(),
                ch.GetOutputPort("value").Eval(ctx),
                ch.GetOutputPort("age").Eval(ctx),
                ch.stats(ctx),
            )
        )
    (x0, v0, a0, s0), (x1, v1, a1, s1) = states
    np.testing.assert_array_equal(x0, x1)
    np.testing.assert_array_equal(v0, v1)
    np.testing.assert_array_equal(a0, a1)
    assert s0 == s1 and s0["packets_sent"] == 26
    assert v0[0] == pytest.approx(0.25 + 1e-6, abs=1e-12)  # sampled 1 us after 0.25 s


def test_fixed_delay():
    out, stats = _run(0.6, log_period=0.001, delay=0.035)
    t, v = out["t"], out["value"]
    late = t >= 0.035
    # The newest packet sent at k T with k T + 35 ms <= t.
    expected = np.floor((t[late] - 0.035) / T + 1e-9) * T
    np.testing.assert_allclose(v[late], expected, atol=1e-12)
    assert (v[~late] == 0.0).all()  # the initial value until the first packet arrives
    np.testing.assert_allclose(out["latency"][late], 0.035, atol=1e-12)
    assert out["age"][late].max() <= T + 1e-9  # (before the first arrival it grows)


def test_jitter_reorders_but_the_receiver_keeps_the_newest():
    seed, stream, jitter, n = 4, 1, 0.03, 100
    out, _ = _run(
        n * T - 1e-6, log_period=0.001, delay=0.005, jitter=jitter, seed=seed, stream=stream
    )
    u = _draws(seed, stream, n)
    send = np.arange(n) * T
    arrival = send + 0.005 + jitter * u[:, 1]
    assert (np.diff(arrival) < 0).any()  # the draws do reorder packets
    t, v = out["t"], out["value"]
    for ti, vi in zip(t[t >= 0.04], v[t >= 0.04], strict=True):
        arrived = send[arrival <= ti + 1e-9]
        assert vi == pytest.approx(arrived.max(), abs=1e-12)
    assert (np.diff(v) >= 0).all()  # never an older packet after a newer one


def test_independent_loss_rate_and_counts():
    n = 2000
    out, stats = _run(n * T - 1e-6, loss=0.3, seed=7)
    lost = out["value"] != out["hold"]  # delay 0: a kept packet shows with the hold
    assert stats["packets_sent"] == n
    assert stats["packets_lost"] == int(lost[:n].sum())
    assert 0.26 < stats["packets_lost"] / n < 0.34
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
    assert 1.2 < runs.mean() < 1.7  # independent: mean run 1 / (1 - 0.3) = 1.43


def test_bursty_loss_keeps_the_rate_with_longer_runs():
    n = 4000
    out, stats = _run(n * T - 1e-6, loss=0.3, burst_length=5.0, seed=7)
    lost = out["value"] != out["hold"]
    assert 0.22 < stats["packets_lost"] / n < 0.38
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
    assert 4.0 < runs.mean() < 6.0
    assert stats["largest_gap_s"] >= 10 * T


def test_outage_freezes_the_receiver_and_its_age_grows():
    out, stats = _run(0.8, log_period=0.001, outages=[(0.2, 0.3)])
    t, v, age = out["t"], out["value"], out["age"]
    during = (t >= 0.2) & (t < 0.5)
    np.testing.assert_allclose(v[during], 0.19, atol=1e-12)
    assert age[during].max() == pytest.approx(0.31 - 0.001, abs=1.5e-3)
    assert stats["packets_lost"] == 30
    assert stats["largest_gap_s"] == pytest.approx(0.31, abs=1e-9)
    after = t > 0.5 + 1e-9  # (loggers at an event time see the values before it)
    np.testing.assert_allclose(v[after], out["hold"][after], atol=1e-12)


def test_same_seed_same_run_other_seed_other_run():
    a, _ = _run(1.0, loss=0.2, jitter=0.02, seed=1)
    b, _ = _run(1.0, loss=0.2, jitter=0.02, seed=1)
    c, _ = _run(1.0, loss=0.2, jitter=0.02, seed=2)
    np.testing.assert_array_equal(a["value"], b["value"])
    assert not np.array_equal(a["value"], c["value"])


def test_bad_parameters_fail_at_construction():
    with pytest.raises(ValueError, match="loss"):
        CommunicationChannel(1, T, loss=1.0)
    with pytest.raises(ValueError, match="bursts"):
        CommunicationChannel(1, T, loss=0.9, burst_length=2.0)


def test_auto_feedback_law_numbers():
    from drake_teleop.link.feedback import coupling_scale
    from drake_teleop.link.link_config import FeedbackConfig

    t0 = FeedbackConfig().round_trip_threshold_s
    assert t0 == pytest.approx(2 * 2.0 / 60.0)  # 2 K_v / K_p of the local gains
    assert coupling_scale("auto", 0.0, t0, False) == 1.0
    assert coupling_scale("auto", t0, t0, False) == 1.0
    assert coupling_scale("auto", 0.4, t0, False) == pytest.approx(0.0667 / 0.4, rel=1e-3)
    assert coupling_scale("auto", 0.01, t0, True) == 0.0  # stale feedback: unilateral
    assert coupling_scale("full", 0.4, t0, True) == 1.0
    assert coupling_scale("none", 0.0, t0, False) == 0.0


class _Reference(LeafSystem):
    """A moving pose ``[p (3), q (4)]`` and twist (6) of the time, as a mapping sends."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("y", BasicVector(13), self._calc)

    def _calc(self, context, output):
        t = context.get_time()
        half = 0.5 * np.sin(t)
        output.SetFromVector(
            [0.4 + 0.1 * t, np.cos(3 * t), 0.3, np.cos(half), 0, 0, np.sin(half)] + [0.1] * 6
        )


class _CountingFeedback(DelayAwareFeedback):
    calls = 0

    def _calc_out(self, context, value):
        type(self).calls += 1
        super()._calc_out(context, value)


class _Stepper(LeafSystem):
    """A 1 kHz discrete update that reads the shaped pose, as the local controller does."""

    def __init__(self):
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", 7)
        self.DeclareDiscreteState(7)
        self.DeclarePeriodicDiscreteUpdateEvent(1e-3, 0.0, self._update)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(0).SetFromVector(self._u.Eval(context))
        return EventStatus.Succeeded()


def _feedback_run(channel_kw, stale_timeout, ideal_link_period):
    """Reference -> channel -> feedback (auto) -> a 1 kHz reader; the 1 ms log of the
    shaped pose and coupling, and how often the feedback computed them."""
    from drake_teleop.common.signals import Splitter

    b = DiagramBuilder()
    ref = b.AddSystem(_Reference())
    ch = b.AddSystem(CommunicationChannel(13, T, **channel_kw))
    split = b.AddSystem(Splitter([7, 6]))
    _CountingFeedback.calls = 0
    fb = b.AddSystem(
        _CountingFeedback(
            "auto",
            round_trip_threshold=0.067,
            stale_timeout=stale_timeout,
            ideal_link_period=ideal_link_period,
        )
    )
    local = b.AddSystem(ConstantVectorSource([0.5, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0]))
    reader = b.AddSystem(_Stepper())
    b.Connect(ref.get_output_port(), ch.GetInputPort("input"))
    b.Connect(ch.GetOutputPort("value"), split.get_input_port(0))
    b.Connect(split.get_output_port(0), fb.GetInputPort("reference_pose"))
    b.Connect(split.get_output_port(1), fb.GetInputPort("reference_velocity"))
    b.Connect(ch.GetOutputPort("latency"), fb.GetInputPort("latency"))
    b.Connect(ch.GetOutputPort("age"), fb.GetInputPort("age"))
    b.Connect(local.get_output_port(), fb.GetInputPort("ee_pose"))
    b.Connect(fb.GetOutputPort("desired_pose"), reader.get_input_port(0))
    pose = LogVectorOutput(fb.GetOutputPort("desired_pose"), b, 1e-3)
    coupling = LogVectorOutput(fb.GetOutputPort("coupling"), b, 1e-3)
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(1.0)
    ctx = sim.get_context()
    logs = [g.FindLog(ctx).data() for g in (pose, coupling)]
    return logs, _CountingFeedback.calls


def test_auto_feedback_over_an_ideal_link_is_evaluated_per_packet_in_the_same_floats():
    # Auto mode reads the packet's age at every step; over a link that neither delays
    # nor loses, the age never reaches the stale timeout and the latency is 0, so s = 1
    # throughout and the feedback need only run when a packet arrives.
    (pose0, s0), per_step = _feedback_run({}, 0.1, None)
    (pose1, s1), per_packet = _feedback_run({}, 0.1, T)
    assert per_step >= 1000 and per_packet <= 105
    np.testing.assert_array_equal(pose1, pose0)
    assert (s1 == 1.0).all() and (s0 == 1.0).all()
    # The reference moves, so equal logs are not two constants.
    assert np.ptp(pose0[0]) > 0.05
    # A timeout the age can reach keeps the per-step check (here it goes stale: s = 0).
    (_, s2), calls = _feedback_run({}, 0.005, T)
    assert calls >= 1000 and (s2 == 0.0).any()
