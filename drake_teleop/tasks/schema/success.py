"""A task's success predicates, evaluated on where its objects are.

:func:`evaluate_success` takes each side's object poses (and valve angles) at one instant,
however a runner got them (a plant's state at the end of a trial, or at each logged
step), and returns each predicate's verdict and the value it was judged on.
"""

import numpy as np
from pydrake.math import RigidTransform

from drake_teleop.tasks.schema.config import TaskConfig
from drake_teleop.tasks.schema.geometry import frame_transforms, object_transforms

__all__ = ["DROP_MARGIN_M", "angle_between_deg", "evaluate_success"]

#: ``not_dropped``: a free object that ends more than this below where it started fell
#: (off the table, or out of the hand on the way) (m).
DROP_MARGIN_M = 0.05


def angle_between_deg(R_a, R_b) -> float:
    """The angle (degrees) of the rotation taking orientation ``R_a`` to ``R_b``."""
    R = R_a.inverse().multiply(R_b).matrix()
    return float(np.degrees(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0))))


def evaluate_success(
    task: TaskConfig,
    X_WO: dict,
    valve_deg: dict | None = None,
    X_WO_start: dict | None = None,
    base=None,
) -> list[dict]:
    """Each of ``task.success``'s predicates judged on the given state.

    Args:
        task: the task.
        X_WO: ``{side: {object name: RigidTransform}}``: where the objects are (those left
            out: where they start).
        valve_deg: ``{side: {valve name: degrees}}``: how far each valve turned.
        X_WO_start: ``{side: {object name: RigidTransform}}``: where they started (left
            out: the task's poses); ``not_dropped`` compares with it.
        base: the folder ``file`` models' paths start from.

    Returns:
        One dict per predicate, in order: ``check``, ``side``, ``object``, ``ok`` and the
        values judged (``distance_m``/``angle_deg`` of ``at_frame``, ``angle_deg`` of
        ``upright``, ``turned_deg``, ``drop_m`` (the largest fall) of ``not_dropped``).
    """
    valve_deg = valve_deg or {}
    out = []
    for s in task.success:
        start = {**object_transforms(task, s.side), **((X_WO_start or {}).get(s.side, {}))}
        now = {**start, **X_WO.get(s.side, {})}
        r = {"check": s.check, "side": s.side, "object": s.object}
        if s.check == "at_frame":
            X_WF = frame_transforms(task, s.side, base, X_WO=now)[s.frame]
            X_O: RigidTransform = now[s.object]
            d = float(np.linalg.norm(X_O.translation() - X_WF.translation()))
            a = angle_between_deg(X_O.rotation(), X_WF.rotation())
            r.update(distance_m=d, angle_deg=a, ok=bool(d <= s.distance_m and a <= s.angle_deg))
        elif s.check == "upright":
            z = now[s.object].rotation().matrix()[:, 2]
            a = float(np.degrees(np.arccos(np.clip(z[2], -1.0, 1.0))))
            r.update(angle_deg=a, ok=bool(a <= s.angle_deg))
        elif s.check == "turned":
            deg = valve_deg.get(s.side, {}).get(s.object)
            turned = float("nan") if deg is None else float(deg)
            r.update(turned_deg=turned, ok=bool(deg is not None and turned >= s.at_least_deg))
        elif s.check == "not_dropped":
            free = [o.name for o in getattr(task, s.side).objects if o.kind == "free"]
            falls = [start[n].translation()[2] - now[n].translation()[2] for n in free]
            drop = float(max(falls, default=0.0))
            r.update(drop_m=drop, ok=bool(drop <= DROP_MARGIN_M))
        out.append(r)
    return out
