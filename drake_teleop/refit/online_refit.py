"""Wiring of the online re-fit into the bilateral diagram.

Per side the valves' true grasp poses (:class:`GraspPoseTruth`, from the plant) go through
an :class:`~drake_teleop.refit.pose_estimator.ObjectPoseEstimator`; the
:class:`~drake_teleop.refit.mapping_updater.MappingUpdater` sees only those estimates
and feeds both mapping systems.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import Poses
from drake_teleop.refit.mapping_updater import FitFunction, MappingUpdater, smoothstep
from drake_teleop.refit.mapping_updater_config import MappingUpdaterConfig
from drake_teleop.refit.pose_estimator import ObjectPoseEstimator
from drake_teleop.refit.pose_estimator_config import ObjectPoseEstimatorConfig
from drake_teleop.world.valve_model import valve_grasp_pose


class GraspPoseTruth(LeafSystem):
    """The valves' grasp poses (handle at angle 0) from the plant's body poses.

    .. pydrake_system::

        name: GraspPoseTruth
        input_ports:
        - body_poses
        output_ports:
        - grasp_poses

    Ports:
        body_poses (abstract): the plant's ``get_body_poses_output_port()``.
        grasp_poses (7 N): ``[p, q wxyz]`` of each valve's grasp, in the plant's world.
    """

    def __init__(self, plant, valves):
        super().__init__()
        self._items = []
        for v in valves:
            frame = v.valve_frame
            self._items.append((int(frame.body().index()), frame.GetFixedPoseInBodyFrame(), v))
        self._in = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self.DeclareVectorOutputPort("grasp_poses", BasicVector(7 * len(valves)), self._calc)

    def _calc(self, context, output) -> None:
        poses = self._in.Eval(context)
        out = np.empty(7 * len(self._items))
        for k, (body, X_BV, v) in enumerate(self._items):
            X_WG = valve_grasp_pose(poses[body].multiply(X_BV), v.params, 0.0)
            out[7 * k : 7 * k + 3] = X_WG.translation()
            out[7 * k + 3 : 7 * k + 7] = X_WG.rotation().ToQuaternion().wxyz()
        output.SetFromVector(out)


@dataclass
class OnlineRefit:
    """What :func:`MakeBilateralTeleopDiagram` needs to re-fit the mapping online.

    Attributes:
        fit: ``fit(local, remote, previous) -> Mapping``.
        initial_local, initial_remote: the valves' grasp poses the initial mapping was
            fitted on (and the estimators publish until their first sample).
        extra_local, extra_remote: fixed points added to every re-fit (via-points).
        updater: thresholds, swap window, latency.
        estimator: camera rate, latency, noise, seed (one estimator per side; the remote
            one is seeded ``seed + 1``).
        operator_waits: wire the updater's ``busy`` to a ``ScriptedOperator``'s, so the
            operator holds at each pre-grasp pose while a re-fit is pending or a swap
            blends (our operator model, not the paper's).
    """

    fit: FitFunction
    initial_local: Poses
    initial_remote: Poses
    extra_local: Poses | None = None
    extra_remote: Poses | None = None
    updater: MappingUpdaterConfig = field(default_factory=MappingUpdaterConfig)
    estimator: ObjectPoseEstimatorConfig = field(default_factory=ObjectPoseEstimatorConfig)
    operator_waits: bool = True


def add_online_refit(builder, refit: OnlineRefit, plants: dict, valves: dict, mapping, add):
    """Adds the truth, estimator and updater systems; returns the updater."""
    import dataclasses

    upd = add(
        MappingUpdater(
            mapping,
            refit.fit,
            refit.initial_local,
            refit.initial_remote,
            extra_local=refit.extra_local,
            extra_remote=refit.extra_remote,
            config=refit.updater,
        ),
        "mapping_updater",
    )
    for k, side in enumerate(("local", "remote")):
        initial = refit.initial_local if side == "local" else refit.initial_remote
        if len(valves.get(side, [])) != len(initial):
            raise ValueError(
                f"online re-fit: {side} has {len(valves.get(side, []))} simulated valves but "
                f"the fit data {len(initial)}"
            )
        truth = add(GraspPoseTruth(plants[side], valves[side]), f"{side}_grasp_truth")
        builder.Connect(plants[side].get_body_poses_output_port(), truth.get_input_port())
        cfg = dataclasses.replace(refit.estimator, seed=refit.estimator.seed + k)
        x0 = np.hstack([initial.positions, initial.quaternions]).reshape(-1)
        est = add(ObjectPoseEstimator(x0, cfg), f"{side}_pose_estimator")
        builder.Connect(truth.get_output_port(), est.get_input_port())
        builder.Connect(est.get_output_port(), upd.GetInputPort(f"{side}_estimates"))
    return upd


def swap_steps(
    swaps: list, blend_s: float, t_local, local_pose, *, tick_s=0.001, update_period_s=0.01
) -> dict:
    """What the swaps alone add to the mapped remote reference, and its largest steps.

    During a swap the mapping in use is ``BlendedMapping(old, new, s(t))``, whose position
    is ``phi_old(x) + s(t) (phi_new(x) - phi_old(x))``: the swap's part of the reference
    is ``d(t) = s(t) D(x(t))``, ``D = phi_new - phi_old``, and the rest is the operator's
    own motion through the old mapping. This evaluates ``d`` along the logged local hand
    pose ``x(t)`` (linearly interpolated between the log's samples) and returns the
    largest change of ``d``:

    - ``max_swap_step_m``: between two ``tick_s`` (1 ms) ticks, i.e. as if the reference
      were updated every tick (the swap alone, the bound a seamless swap keeps);
    - ``max_swap_step_per_update_m``: between two updates of the ``update_period_s``
      reference hold (what the remote side receives per held step, swap only);
    - ``max_swap_shift_m``: the largest ``|d|``, how far the swaps moved the reference.

    The forward mapping's output is measured, before the reference hold and the safety
    layer. A swap's window ends early where the next swap starts (that one blends from
    the frozen blend, so ``d`` stays continuous). All three are ``None`` without swaps.

    Args:
        swaps: ``MappingUpdater.swaps(context)``: ``(t_start, old, new)`` each.
        blend_s: the swap window (s).
        t_local, local_pose: the local end effector's logged times ``(N,)`` and poses
            ``(N, 7)`` ``[p, q wxyz]`` (the forward mapping's input).
    """
    out = {"max_swap_step_m": None, "max_swap_step_per_update_m": None, "max_swap_shift_m": None}
    if not swaps:
        return out
    t_local = np.asarray(t_local, dtype=float)
    local_pose = np.asarray(local_pose, dtype=float)
    tick, upd, shift = 0.0, 0.0, 0.0
    for k, (t0, old, new) in enumerate(swaps):
        t1 = t0 + blend_s
        if k + 1 < len(swaps):
            t1 = min(t1, swaps[k + 1][0])
        for dt, aligned in ((tick_s, False), (update_period_s, True)):
            if aligned:  # the hold's update times inside the window, and the one before
                n0 = np.floor(t0 / dt + 1e-9)
                times = np.arange(n0, np.floor(t1 / dt + 1e-9) + 1) * dt
            else:
                times = t0 + dt * np.arange(int(np.floor((t1 - t0) / dt + 1e-9)) + 1)
            x = np.stack([np.interp(times, t_local, local_pose[:, i]) for i in range(7)], axis=1)
            q = quat.normalize(x[:, 3:])
            D = new.forward(x[:, :3], q)[0] - old.forward(x[:, :3], q)[0]
            s = np.array([smoothstep((ti - t0) / blend_s) for ti in times])
            d = s[:, None] * D
            step = np.linalg.norm(np.diff(d, axis=0), axis=1).max(initial=0.0)
            if aligned:
                upd = max(upd, step)
            else:
                tick = max(tick, step, float(np.linalg.norm(d[0])))
                shift = max(shift, float(np.linalg.norm(d, axis=1).max()))
    out.update(max_swap_step_m=tick, max_swap_step_per_update_m=upd, max_swap_shift_m=shift)
    return out
