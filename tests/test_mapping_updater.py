"""Online re-fitting: BlendedMapping, the NN fine-tune, and the MappingUpdater
in a small diagram (estimates from a trajectory source, no plant)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_teleop.mappings import (
    FlowMapping,
    IterativeMapping,
    Poses,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.blend import BlendedMapping
from drake_teleop.refit.mapping_updater import MappingUpdater
from drake_teleop.refit.mapping_updater_config import MappingUpdaterConfig
from drake_teleop.refit.refit_worker import RefitProcessPool
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.fits import RefitFunction
from drake_teleop.tasks.valve.scene.geometry import grasp_poses
from drake_teleop.teleop.mapping_system import PoseMappingSystem


def _moved(poses: Poses, k: int, dp, angle_deg: float) -> Poses:
    """``poses`` with pose ``k`` moved by ``dp`` and turned by ``angle_deg`` about z."""
    p = poses.positions.copy()
    q = poses.quaternions.copy()
    p[k] += dp
    q[k] = quat.multiply(quat.from_axis_angle(np.array([0, 0, 1.0]), np.deg2rad(angle_deg)), q[k])
    return Poses(p, q)


@pytest.fixture(scope="module")
def scene_poses():
    local, remote = grasp_poses(valve_scene.load_scene("default"))
    moved = _moved(remote, 0, [0.06, 0.0, 0.0], 15.0)  # the moving scenes' 6 cm / 15 degree move
    return local, remote, moved


def test_blended_mapping_is_between_and_inverts_exactly(scene_poses):
    local, remote, moved = scene_poses
    a = IterativeMapping.fit(local, remote)
    b = IterativeMapping.fit(local, moved)
    x = local.positions[0] + np.array([0.01, -0.02, 0.03])
    q = local.quaternions[0]
    pa, qa = a.forward(x, q)
    pb, qb = b.forward(x, q)
    assert np.linalg.norm(pa - pb) > 0.03  # the two mappings differ there
    for s in (0.0, 0.3, 0.7, 1.0):
        m = BlendedMapping(a, b, s)
        p2, q2 = m.forward(x, q)
        assert np.allclose(p2, (1 - s) * pa + s * pb, atol=1e-12)
        # slerp: the angles from both ends add up to the angle between them
        assert quat.angle(q2, qa) + quat.angle(q2, qb) == pytest.approx(quat.angle(qa, qb))
        p1, q1 = m.backward(p2, q2)
        assert np.linalg.norm(p1 - x) < 1e-9 and quat.angle(q1, q) < 1e-9
        assert m.newton_failures == 0
    with pytest.raises(ValueError, match=r"blend weight s must lie in \[0, 1\]"):
        BlendedMapping(a, b, 1.5)
    with pytest.raises(TypeError, match="transient"):
        BlendedMapping(a, b, 0.5).save("/nonexistent/x.npz")


@pytest.mark.slow
def test_nn_fine_tune_starts_from_the_given_weights(scene_poses):
    local, remote, moved = scene_poses
    m = FlowMapping.fit(local, remote, progress=False, max_steps=4000)
    assert m.fit_report.converged
    # On the same data the start is already converged: not one Adam step is taken.
    same = FlowMapping.fit(local, remote, progress=False, initial=m, max_steps=10)
    assert same.fit_report.converged and same.fit_report.extra["adam_steps"] == 0
    # After the move it converges again, from m's weights and normalisation.
    tuned = FlowMapping.fit(local, moved, progress=False, initial=m, max_steps=4000)
    assert tuned.fit_report.converged
    p2, _ = tuned.forward(local.positions, local.quaternions)
    assert np.linalg.norm(p2[0] - moved.positions[0]) < 3e-3
    with pytest.raises(Exception, match="architecture"):
        FlowMapping.fit(local, moved, progress=False, initial=m, hidden_units=8)


def _vec(poses):
    return np.hstack([poses.positions, poses.quaternions]).reshape(-1)


def _fit(lp, rp, previous):
    return IterativeMapping.fit(lp, rp)


def _run_updater(scene_poses, config, t_end=0.9, t_move=0.1, fit=_fit, steps=None, in_turns=False):
    """Estimates: the remote object 0 jumps by 6 cm / 15 deg at ``t_move`` (a camera
    seeing the moved block), or along ``steps`` (``[(t, poses), ...]``). A forward
    mapping system maps the local grasp 0 (held still); a backward one maps its output
    back."""
    from pydrake.trajectories import PiecewisePolynomial

    local, remote, moved = scene_poses
    vec = _vec
    if steps is None:
        steps = [(t_move, moved)]
    steps = [(0.0, remote), *steps, (t_end + 1.0, steps[-1][1])]

    initial = IterativeMapping.fit(local, remote)
    b = DiagramBuilder()
    upd = b.AddSystem(MappingUpdater(initial, fit, local, remote, config=config))
    traj = PiecewisePolynomial.ZeroOrderHold(
        [t for t, _ in steps], np.stack([vec(p) for _, p in steps], axis=1)
    )
    from pydrake.systems.primitives import TrajectorySource

    src = b.AddSystem(TrajectorySource(traj))
    b.Connect(src.get_output_port(), upd.GetInputPort("remote_estimates"))
    b.Connect(
        b.AddSystem(ConstantVectorSource(vec(local))).get_output_port(),
        upd.GetInputPort("local_estimates"),
    )
    fwd = b.AddSystem(PoseMappingSystem(initial, direction="forward", mapping_input=True))
    bwd = b.AddSystem(PoseMappingSystem(initial, direction="backward", mapping_input=True))
    ee = np.concatenate([local.positions[0], local.quaternions[0]])
    b.Connect(b.AddSystem(ConstantVectorSource(ee)).get_output_port(), fwd.GetInputPort("ee_pose"))
    zero = b.AddSystem(ConstantVectorSource(np.zeros(6))).get_output_port()
    b.Connect(zero, fwd.GetInputPort("ee_velocity"))
    b.Connect(zero, bwd.GetInputPort("ee_velocity"))
    b.Connect(fwd.GetOutputPort("desired_pose"), bwd.GetInputPort("ee_pose"))
    for s in (fwd, bwd):
        b.Connect(upd.GetOutputPort("mapping"), s.GetInputPort("mapping"))
    log_f = LogVectorOutput(fwd.GetOutputPort("desired_pose"), b, 0.001)
    log_b = LogVectorOutput(bwd.GetOutputPort("desired_pose"), b, 0.001)
    log_s = LogVectorOutput(upd.GetOutputPort("blend_weight"), b, 0.001)
    log_busy = LogVectorOutput(upd.GetOutputPort("busy"), b, 0.001)
    diagram = b.Build()
    if in_turns:  # two simulators of this diagram, advanced in turns, one updater
        sims = [Simulator(diagram) for _ in range(2)]
        try:
            for t in np.arange(0.05, t_end + 1e-9, 0.05):
                for sim in sims:
                    sim.AdvanceTo(t)
        finally:
            upd.close()
        return [
            (
                upd.refits(upd.GetMyContextFromRoot(sim.get_context())),
                log_f.FindLog(sim.get_context()).data().T,
            )
            for sim in sims
        ]
    sim = Simulator(diagram)
    try:
        sim.AdvanceTo(t_end)
    finally:
        upd.close()
    ctx = sim.get_context()
    logs = [lg.FindLog(ctx).data().T for lg in (log_f, log_b, log_s, log_busy)]
    if steps is not None and len(steps) > 3:
        uc = upd.GetMyContextFromRoot(ctx)
        return upd.refits(uc), logs, upd.superseded(uc), upd.current_mapping(uc)
    return upd.refits(upd.GetMyContextFromRoot(ctx)), logs, ee, moved


@pytest.mark.slow
def test_updater_refits_after_a_move_and_swaps_without_a_jump(scene_poses):
    config = MappingUpdaterConfig(latency_s=0.02, blend_s=0.5)
    refits, (ref, back, s, busy), ee, moved = _run_updater(scene_poses, config)
    assert len(refits) == 1
    r = refits[0]
    assert r["t_request"] == pytest.approx(0.1) and r["converged"] and r["error"] is None
    assert r["steps"] >= 1 and r["worker"] == "thread"
    assert r["latency_ms"] == pytest.approx(20.0, abs=1e-6)  # the configured latency
    # Before the swap the reference is the old remote grasp, after it the moved one (to
    # the fits' tolerance: 1 mm mean, 2.05 mm at this grasp).
    _, remote, _ = scene_poses
    assert np.linalg.norm(ref[50, :3] - remote.positions[0]) < 3e-3
    assert np.linalg.norm(ref[-1, :3] - moved.positions[0]) < 3e-3
    assert quat.angle(ref[-1, 3:], moved.quaternions[0]) < 0.05
    # The blend runs 0.5 s from t = 0.12 s; it is 1 before and after.
    assert s[100, 0] == 1.0 and s[-1, 0] == 1.0 and 0.4 < s[370, 0] < 0.6
    # busy: 0 before the request (t = 0.1 s), 1 while the fit is pending (0.10-0.12 s)
    # and the blend runs (0.12-0.62 s), 0 after.
    assert busy[50, 0] == 0.0 and busy[-1, 0] == 0.0
    assert busy[105, 0] == 1.0 and busy[370, 0] == 1.0 and busy[615, 0] == 1.0
    assert busy[630, 0] == 0.0
    steps = np.linalg.norm(np.diff(ref[:, :3], axis=0), axis=1)
    assert steps.max() <= 2e-3, steps.max()  # target: <= 2 mm between 1 ms ticks
    # Backward stays the inverse of forward through the swap: the round trip is exact.
    assert np.abs(back[:, :3] - ee[:3]).max() < 1e-8
    assert quat.angle(back[:, 3:], np.tile(ee[3:], (len(back), 1))).max() < 1e-8
    # Without the window (1 ms) the same swap makes the reference jump by centimetres.
    _, (ref_jump, _, _, _), _, _ = _run_updater(
        scene_poses, MappingUpdaterConfig(latency_s=0.02, blend_s=0.001)
    )
    assert np.linalg.norm(np.diff(ref_jump[:, :3], axis=0), axis=1).max() > 0.03


@pytest.mark.slow
def test_updater_measured_latency_is_the_fit_time(scene_poses):
    refits, _, _, _ = _run_updater(scene_poses, MappingUpdaterConfig(), t_end=0.6)
    assert len(refits) == 1
    r = refits[0]
    # Never earlier in simulated time than the fit took in wall-clock time, and at an
    # update tick (every 10 ms); later when this fast little diagram outran the worker.
    assert r["latency_ms"] >= r["fit_wall_ms"] - 1e-9
    assert r["latency_ms"] / 10.0 == pytest.approx(round(r["latency_ms"] / 10.0), abs=1e-6)
    assert r["converged"] and r["error"] is None


def test_updater_config_is_checked():
    with pytest.raises(ValueError, match="MappingUpdaterConfig.blend_s must be > 0"):
        MappingUpdaterConfig(blend_s=0.0).validate()
    with pytest.raises(ValueError, match="latency_s must be None or >= 0"):
        MappingUpdaterConfig(latency_s=-1.0).validate()


@pytest.mark.slow
def test_a_fit_superseded_by_newer_estimates_is_cancelled(scene_poses):
    """The estimates move 3 cm at 0.1 s, then 3 cm more at 0.15 s, while the first fit
    waits for its 0.2 s latency: only the newest data's fit lands."""
    local, remote, moved = scene_poses
    half = _moved(remote, 0, [0.03, 0.0, 0.0], 7.5)
    seen = []

    def fit(lp, rp, previous, should_stop):
        seen.append(should_stop)
        return IterativeMapping.fit(lp, rp)

    config = MappingUpdaterConfig(latency_s=0.2)
    refits, (ref, _, _, _), superseded, current = _run_updater(
        scene_poses, config, t_end=1.2, fit=fit, steps=[(0.1, half), (0.15, moved)]
    )
    assert superseded == [{"t_request": pytest.approx(0.1), "t_superseded": pytest.approx(0.15)}]
    assert len(refits) == 1 and refits[0]["t_request"] == pytest.approx(0.15)
    assert refits[0]["t_available"] == pytest.approx(0.35)
    # The fit was told: the first request's should_stop turned true, the second's not.
    assert len(seen) == 2 and seen[0]() and not seen[1]()
    # The mapping in use fits the final estimates, and the reference went there directly.
    p2, _ = current.forward(local.positions, local.quaternions)
    assert np.linalg.norm(p2[0] - moved.positions[0]) < 3e-3
    assert np.linalg.norm(ref[-1, :3] - moved.positions[0]) < 3e-3


@pytest.mark.slow
def test_process_worker_gives_the_thread_workers_result(scene_poses):
    """With a configured latency the swap is deterministic: a fit in a worker process
    gives the same reference, sample for sample, as one in a thread."""
    from drake_teleop.tasks.valve.fits import RefitFunction

    fit = RefitFunction("iterative")
    runs = {}
    for worker in ("thread", "process"):
        config = MappingUpdaterConfig(latency_s=0.02, worker=worker)
        refits, (ref, _, s, _), _, _ = _run_updater(scene_poses, config, t_end=0.7, fit=fit)
        assert len(refits) == 1 and refits[0]["worker"] == worker and refits[0]["converged"]
        assert refits[0]["wait_wall_ms"] >= refits[0]["fit_wall_ms"] > 0
        runs[worker] = (ref, s)
    assert np.array_equal(runs["thread"][0], runs["process"][0])
    assert np.array_equal(runs["thread"][1], runs["process"][1])
    # ... and the swap did move the reference (by the 6 cm of the move).
    assert np.linalg.norm(runs["process"][0][-1, :3] - runs["process"][0][0, :3]) > 0.05
    # Two simulators of one updater, advanced in turns, share its worker process but
    # nothing else: each swaps once, at its own time, and each reference is the one of
    # the run alone.
    config = MappingUpdaterConfig(latency_s=0.02, worker="process")
    for refits, ref in _run_updater(scene_poses, config, t_end=0.7, fit=fit, in_turns=True):
        assert len(refits) == 1 and refits[0]["t_available"] == pytest.approx(0.12)
        n = len(runs["process"][0])  # (advancing in chunks adds the last tick's sample)
        assert len(ref) >= n and np.array_equal(ref[:n], runs["process"][0])


def test_a_fit_in_the_worker_process_is_the_fit_here(scene_poses):
    """The worker process's round trip alone (the slow tests above run it in a diagram):
    the iterative re-fit sent to ``_refit_server`` comes back as the one computed here,
    and the worker ends with the pool."""
    local, _, moved = scene_poses
    fit = RefitFunction("iterative")
    pool = RefitProcessPool()
    try:
        future, _ = pool.submit(fit, local, moved, None, False)
        mapping, fit_s = future.result(timeout=120)
    finally:
        pool.shutdown()
    assert not pool.running and fit_s > 0
    here = fit(local, moved, None)
    for a, b in zip(
        mapping.forward(local.positions, local.quaternions),
        here.forward(local.positions, local.quaternions),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)


def test_updater_worker_settings_are_checked(scene_poses):
    local, remote, _ = scene_poses
    with pytest.raises(ValueError, match="MappingUpdaterConfig.worker must be one of"):
        MappingUpdaterConfig(worker="gpu").validate()
    with pytest.raises(ValueError, match="worker='process' needs a picklable fit function"):
        MappingUpdater(
            IterativeMapping.fit(local, remote),
            lambda lp, rp, prev: IterativeMapping.fit(lp, rp),
            local,
            remote,
            config=MappingUpdaterConfig(worker="process"),
        )


@pytest.mark.slow
def test_process_worker_stops_a_cancelled_fit_and_ends_with_its_parent(scene_poses):
    """A cancelled NN fine-tune stops within its training loop (the worker is free for
    the next request), the worker is out of the terminal's reach of Ctrl-C (its own
    session), and it ends when the pool shuts down, or when its parent dies."""
    import os
    import subprocess
    import sys
    import time

    from drake_teleop.refit.refit_worker import (
        RefitCancelled,
        RefitJob,
        RefitProcessPool,
    )
    from drake_teleop.tasks.valve.fits import RefitFunction

    local, remote, moved = scene_poses
    pool = RefitProcessPool()
    try:
        pool.start()
        assert os.getsid(pool.pid) != os.getsid(0)
        # Far tolerances out of reach: this fit would run for its whole 60 s budget.
        endless = RefitFunction("nn", (("position_tolerance", 1e-9), ("max_seconds", 60.0)))
        # The worker is up and has loaded the NN's kernels (one training step).
        warm, _ = pool.submit(RefitFunction("nn", (("max_steps", 1),)), local, remote, None, True)
        warm.result()
        job = RefitJob(
            endless, local, moved, None, 0.0, estimates=(local, moved), pool=pool, pass_stop=True
        )
        time.sleep(3.0)
        job.cancel()
        job.wait()
        assert isinstance(job.error, RefitCancelled), job.error
        steps = int(str(job.error).split("after ")[1].split()[0])
        assert steps > 0  # it was stopped inside its training loop, not before it began
        # The worker is free again long before the cancelled fit's 60 s were up.
        nxt = RefitJob(
            RefitFunction("iterative"),
            local,
            moved,
            None,
            0.0,
            estimates=(local, moved),
            pool=pool,
            pass_stop=True,
        )
        nxt.wait()
        assert nxt.error is None and nxt.result.fit_report.converged
        assert nxt.wait_wall_s < 30.0
        pid = pool.pid
    finally:
        pool.shutdown()
    assert not _alive(pid)
    # A parent that dies without shutting its pool down takes the worker with it.
    code = (
        "import os, sys; from drake_teleop.refit.refit_worker import RefitProcessPool; "
        "p = RefitProcessPool(); p.start(); print(p.pid, flush=True); os._exit(0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    orphan = int(out.stdout.split()[0])
    for _ in range(600):  # it notices at its next read, after its imports
        if not _alive(orphan):
            break
        time.sleep(0.1)
    else:
        raise AssertionError(f"the worker {orphan} outlived its parent")


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie waiting to be reaped does not)."""
    from pathlib import Path

    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"
