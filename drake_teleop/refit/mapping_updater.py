"""Online re-fitting of the mapping when the objects move, with a seamless swap.

The paper's Discussion leaves this open ("the network [would need] to be re-trained
on-the-fly"). :class:`MappingUpdater` watches the objects' estimated poses; once one has
moved beyond a threshold from the pose the mapping was fitted on, it fits a new mapping
in a background worker (a thread or a process, :mod:`drake_teleop.refit.refit_worker`;
the 1 kHz loop never waits for it, by default), cancels that fit if newer estimates
supersede its data, and when the new mapping is available it blends from the old one to
it over a window (:class:`~drake_teleop.mappings.blend.BlendedMapping`), forward and
backward alike.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle
import weakref
from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.base import Mapping
from drake_teleop.mappings.blend import BlendedMapping
from drake_teleop.mappings.poses import Poses
from drake_teleop.refit.mapping_updater_config import MappingUpdaterConfig
from drake_teleop.refit.refit_worker import (
    RefitJob,
    RefitProcessPool,
    takes_should_stop,
)

#: ``fit(local, remote, previous) -> Mapping``: how a new mapping is made. A fit that also
#: takes a keyword ``should_stop`` gets a callable that turns true once newer estimates
#: supersede the request (it may then raise ``refit_worker.RefitCancelled``).
FitFunction = Callable[[Poses, Poses, Mapping], Mapping]


@dataclasses.dataclass
class _UpdaterState:
    mapping: Mapping
    previous: Mapping | None
    blend_start: float
    fitted_local: Poses
    fitted_remote: Poses
    job: RefitJob | None
    refits: list
    superseded: list
    swaps: list

    def __deepcopy__(self, memo):
        # Mappings and Poses are immutable; only the logs are owned.
        return dataclasses.replace(
            self,
            refits=copy.deepcopy(self.refits, memo),
            superseded=copy.deepcopy(self.superseded, memo),
            swaps=list(self.swaps),
        )


def poses_from_vector(x: np.ndarray) -> Poses:
    """``(7 N,)`` ``[p (3), q wxyz (4)]`` per object -> ``Poses``."""
    x = np.asarray(x, dtype=float).reshape(-1, 7)
    return Poses(x[:, :3], quat.normalize(x[:, 3:]))


def smoothstep(u: float) -> float:
    """``3u^2 - 2u^3`` on [0, 1]: C1, so the reference's velocity has no jump either."""
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


class MappingUpdater(LeafSystem):
    """Re-fits the mapping when the objects' estimated poses move, and swaps seamlessly.

    .. pydrake_system::

        name: MappingUpdater
        input_ports:
        - local_estimates
        - remote_estimates
        output_ports:
        - mapping
        - blend_weight
        - busy

    Ports:
        local_estimates (7 N): the local objects' estimated grasp poses ``[p, q]`` each.
        remote_estimates (7 N): the remote objects' ones.
        mapping (abstract ``Mapping``): the mapping to use now: the current one, or
            during a swap ``BlendedMapping(old, new, s(t))``.
        blend_weight (1): ``s(t)`` (1 outside a swap).
        busy (1): 1 while a re-fit is pending (running or waiting for its availability
            time) or a swap is blending, else 0 (for ``ScriptedOperator``'s ``busy``).

    Every ``config.period_s`` it compares the estimates with the poses the current
    mapping (or the running fit) was fitted on; beyond ``position_threshold_m`` /
    ``angle_threshold_deg`` it starts ``fit(local, remote, current)`` in a worker
    (``config.worker``), with the estimates plus the fixed ``extra_local`` /
    ``extra_remote`` points (via-points); a running fit so superseded is cancelled first.
    The new mapping is used from its availability time on (see
    :class:`MappingUpdaterConfig.latency_s`), blended in over ``blend_s``. All of it
    (mapping, the running request, the logs) lives in the context's abstract state, so two
    simulators never share it. The one member with a life of its own, the worker
    process of ``worker="process"``, holds no simulation's data (see
    :class:`~drake_teleop.refit.refit_worker.RefitProcessPool`): it starts when a
    simulation initialises and ends with :meth:`close` (or when the updater is
    garbage-collected).

    Args:
        initial: the mapping fitted on ``initial_local`` / ``initial_remote``.
        fit: how a new mapping is made (e.g. :func:`drake_teleop.tasks.valve.fits.refit_function`).
        initial_local, initial_remote: the objects' poses ``initial`` was fitted on.
        extra_local, extra_remote: fixed points appended to every re-fit's data.
        config: thresholds, window, latency.
    """

    def __init__(
        self,
        initial: Mapping,
        fit: FitFunction,
        initial_local: Poses,
        initial_remote: Poses,
        *,
        extra_local: Poses | None = None,
        extra_remote: Poses | None = None,
        config: MappingUpdaterConfig | None = None,
    ):
        super().__init__()
        self._config = config or MappingUpdaterConfig()
        self._config.validate()
        if len(initial_local) != len(initial_remote):
            raise ValueError("initial_local and initial_remote must have the same length")
        if (extra_local is None) != (extra_remote is None):
            raise ValueError("give both extra_local and extra_remote, or neither")
        self._fit = fit
        self._pass_stop = takes_should_stop(fit)
        self._extra = None if extra_local is None else (extra_local, extra_remote)
        self._pool = None
        if self._config.worker == "process":
            try:
                pickle.dumps(fit)
            except Exception as e:
                raise ValueError(
                    "MappingUpdaterConfig.worker='process' needs a picklable fit function "
                    f"(a module-level function or object), got {fit!r}: {e}"
                ) from None
            self._pool = RefitProcessPool()
            weakref.finalize(self, self._pool.shutdown)
            warm = self._data(initial_local, initial_remote)
            self._warm_up = (fit, *warm, initial)
            self.DeclareInitializationPublishEvent(self._start_worker)
        n = 7 * len(initial_local)
        self._local_in = self.DeclareVectorInputPort("local_estimates", n)
        self._remote_in = self.DeclareVectorInputPort("remote_estimates", n)
        model = _UpdaterState(
            initial, None, -np.inf, initial_local, initial_remote, None, [], [], []
        )
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(model))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._config.period_s, 0.0, self._update)
        self._mapping_out = self.DeclareAbstractOutputPort(
            "mapping",
            lambda: AbstractValue.Make(initial),
            self._calc_mapping,
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket()},
        )
        self._blend_out = self.DeclareVectorOutputPort(
            "blend_weight",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, self._weight(c)),
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket()},
        )
        self._busy_out = self.DeclareVectorOutputPort(
            "busy",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, 1.0 if self.busy(c) else 0.0),
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket()},
        )

    @property
    def config(self) -> MappingUpdaterConfig:
        return self._config

    def close(self) -> None:
        """End the worker process, if any (stopping a running fit); a later simulation
        starts a new one. Idempotent."""
        if self._pool is not None:
            self._pool.shutdown()

    def _start_worker(self, context) -> None:
        self._pool.start(warm_up=self._warm_up)

    def _st(self, context) -> _UpdaterState:
        return context.get_abstract_state(self._state_index).get_value()

    def refits(self, context) -> list[dict]:
        """The refits so far in ``context`` (those whose mapping was swapped in, or that
        failed): ``t_request``, ``t_available`` (s, simulated), ``latency_ms`` (their
        difference), ``fit_wall_ms`` (the fit alone), ``wait_wall_ms`` (request to
        result in hand, wall clock), ``worker``, ``converged``, ``steps`` (the fit's
        training steps or iterations), ``error``."""
        return [dict(r) for r in self._st(context).refits]

    def superseded(self, context) -> list[dict]:
        """The fits cancelled because newer estimates superseded their data:
        ``t_request`` and ``t_superseded`` (s, simulated)."""
        return [dict(r) for r in self._st(context).superseded]

    def swaps(self, context) -> list[tuple]:
        """``(t_start, old, new)`` per swap: from ``t_start`` for ``blend_s`` the mapping
        in use is ``BlendedMapping(old, new, s(t))`` (``old`` is itself a frozen blend
        when a swap started during another)."""
        return list(self._st(context).swaps)

    def current_mapping(self, context) -> Mapping:
        """The newest mapping in ``context`` (the blend's target during a swap)."""
        return self._st(context).mapping

    def pending(self, context) -> bool:
        """Whether a re-fit is running or waiting for its availability time."""
        return self._st(context).job is not None

    def busy(self, context) -> bool:
        """Whether a re-fit is pending or a swap is still blending at the context's time."""
        return self.pending(context) or self._weight(context) < 1.0

    def _weight(self, context) -> float:
        st = self._st(context)
        if st.previous is None:
            return 1.0
        return smoothstep((context.get_time() - st.blend_start) / self._config.blend_s)

    def _calc_mapping(self, context, value) -> None:
        st = self._st(context)
        s = self._weight(context)
        m = (
            st.mapping
            if st.previous is None or s >= 1.0
            else BlendedMapping(st.previous, st.mapping, s)
        )
        value.set_value(m)

    def _moved(self, st: _UpdaterState, local: Poses, remote: Poses) -> bool:
        c = self._config
        for now, fitted in ((local, st.fitted_local), (remote, st.fitted_remote)):
            dp = np.linalg.norm(now.positions - fitted.positions, axis=1)
            dq = np.rad2deg(quat.angle(now.quaternions, fitted.quaternions))
            if (dp > c.position_threshold_m).any() or (dq > c.angle_threshold_deg).any():
                return True
        return False

    def _data(self, local: Poses, remote: Poses) -> tuple[Poses, Poses]:
        if self._extra is None:
            return local, remote
        return Poses.concatenate(local, self._extra[0]), Poses.concatenate(remote, self._extra[1])

    def _ready(self, job: RefitJob, t: float) -> bool:
        latency = self._config.latency_s
        if latency is None:
            return job.done and t >= job.t_request + job.wait_wall_s
        ready = t >= job.t_request + latency - 1e-12
        if ready and not job.done:
            job.wait()  # deterministic mode: the loop waits for a slow fit
        return ready

    def _update(self, context, state) -> None:
        t = context.get_time()
        st = self._st(context)
        new = dataclasses.replace(
            st, refits=list(st.refits), superseded=list(st.superseded), swaps=list(st.swaps)
        )
        if new.previous is not None and self._weight(context) >= 1.0:
            new.previous = None  # the last swap is over
        local = poses_from_vector(self._local_in.Eval(context))
        remote = poses_from_vector(self._remote_in.Eval(context))
        job = new.job
        if job is not None and self._ready(job, t):
            entry = {
                "t_request": job.t_request,
                "t_available": t,
                "latency_ms": 1e3 * (t - job.t_request),
                "fit_wall_ms": 1e3 * job.fit_wall_s,
                "wait_wall_ms": 1e3 * job.wait_wall_s,
                "worker": job.worker,
                "converged": None,
                "steps": None,
                "error": None if job.error is None else repr(job.error),
            }
            if job.result is not None:
                report = job.result.fit_report
                entry["converged"] = None if report is None else bool(report.converged)
                entry["steps"] = None if report is None else report.iterations
                # Blend from what is in use now (itself a blend if a swap is running).
                s = self._weight(context)
                old = (
                    new.mapping
                    if new.previous is None
                    else BlendedMapping(new.previous, new.mapping, s)
                )
                new.previous, new.mapping, new.blend_start = old, job.result, t
                new.swaps.append((t, old, job.result))
            new.refits.append(entry)
            new.job = job = None
        elif job is not None and self._moved(new, local, remote):
            # Newer estimates supersede the running fit's data: only the newest counts.
            job.cancel()
            new.superseded.append({"t_request": job.t_request, "t_superseded": t})
            new.job = job = None
        if job is None and self._moved(new, local, remote):
            data_l, data_r = self._data(local, remote)
            new.job = RefitJob(
                self._fit,
                data_l,
                data_r,
                new.mapping,
                t,
                estimates=(local, remote),
                pool=self._pool,
                pass_stop=self._pass_stop,
            )
            # What the job fits on, so the same move does not start a second one.
            new.fitted_local, new.fitted_remote = local, remote
        state.get_mutable_abstract_state(self._state_index).set_value(new)
