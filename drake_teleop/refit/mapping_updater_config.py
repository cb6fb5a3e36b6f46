"""Settings of the :class:`~drake_teleop.refit.mapping_updater.MappingUpdater`."""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
import math
import typing
from dataclasses import dataclass

#: Where the fits run (see :mod:`drake_teleop.refit.refit_worker`).
WORKERS = ("thread", "process")


@dataclass
class MappingUpdaterConfig:
    """When the online re-fit starts, when its result counts as available, and the swap.

    Attributes:
        period_s: how often the updater compares the estimates with the fitted data and
            looks for a finished fit (s).
        position_threshold_m, angle_threshold_deg: a re-fit starts once any object's
            estimated pose is this far from the pose the current mapping was fitted on.
            The defaults (15 mm, 5 degrees) stand well above the difference of two
            estimates of a still object under the estimator's default noise (1 mm and
            0.5 degree per axis: a 15 mm / 5 degree difference is a > 7 sigma event), so
            noise alone never triggers a re-fit, and well below the moves they catch.
        blend_s: the swap window: the mapping in use goes from the old to the new one
            with a C1 smoothstep weight over this long (s), so the reference never jumps.
        latency_s: ``None`` (the default): the new mapping becomes available at the first
            update tick at which the worker has finished and the simulated time is at
            least ``t_request + w``, ``w`` the fit's measured wall-clock time (what a real
            system would see; never blocks the loop, so a simulation running faster than
            real time gets it later than ``w``; swap times depend on the machine's load).
            A number: available exactly ``latency_s`` after the request, waiting for the
            worker if it is slower (deterministic swap times, for tests and reproducible
            studies).
        worker: where the fits run (:mod:`drake_teleop.refit.refit_worker`):
            ``"thread"`` (the default; any fit function) or ``"process"`` (a worker
            process started with the simulation, off the simulation's GIL; the fit
            function must be picklable). The valve runs use a process for the NN
            fine-tune and a thread for the iterative fit (milliseconds).

    While a fit runs, estimates that move beyond the thresholds from its data supersede
    it: it is cancelled (its result is never used) and a fit on the newest estimates
    starts, so at most one fit runs and the one that lands is on the newest data.
    """

    period_s: float = 0.01
    position_threshold_m: float = 0.015
    angle_threshold_deg: float = 5.0
    blend_s: float = 0.5
    latency_s: typing.Optional[float] = None  # noqa: UP045 (yaml_load_typed reads Optional)
    worker: str = "thread"

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad field."""
        for name in ("period_s", "position_threshold_m", "angle_threshold_deg", "blend_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"MappingUpdaterConfig.{name} must be > 0, got {v!r}")
        v = self.latency_s
        if v is not None and not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise ValueError(f"MappingUpdaterConfig.latency_s must be None or >= 0, got {v!r}")
        if self.worker not in WORKERS:
            raise ValueError(
                f"MappingUpdaterConfig.worker must be one of {', '.join(WORKERS)}, "
                f"got {self.worker!r}"
            )
