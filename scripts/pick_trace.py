"""Why a pick-and-place trial fails: how the held object sits in the hand when it is set
down.

Runs trial TRIAL of ``drake-teleop run TASK --trials N --seed SEED`` (the same variations)
with METHOD and prints, for the object the plan's first grasp holds: its tilt from upright
and from the hand's axis when the ``place`` step begins, the hand's largest tilt during
the carry before it, how far the remote hand turns during that carry, and where the
object ends (height, tilt, the trial's verdict).

    OMP_NUM_THREADS=1 python scripts/pick_trace.py peg_in_hole direct 2
"""

import argparse

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from drake_teleop.tasks.operator_plan import plan_goals
from drake_teleop.tasks.pick.trial import fit_task_mapping, simulate_task_trial
from drake_teleop.tasks.pick.trials import perturb_task, sample_task_trials
from drake_teleop.tasks.schema import load_task, task_path


def _R(q: np.ndarray) -> RotationMatrix:
    return RotationMatrix(Quaternion(q / np.linalg.norm(q)))


def _tilt_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two unit axes, sign-free (degrees)."""
    return float(np.rad2deg(np.arccos(np.clip(abs(a @ b), -1.0, 1.0))))


def _at(logs: dict, name: str, t: float) -> np.ndarray:
    tl = logs[f"{name}_t"]
    return logs[name][min(np.searchsorted(tl, t), len(tl) - 1)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("task")
    ap.add_argument("method", choices=("iterative", "nn", "direct"))
    ap.add_argument("trial", type=int)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    path = task_path(args.task)
    base = path.parent
    tp = sample_task_trials(args.trial + 1, args.seed)[args.trial]
    task = perturb_task(load_task(path), tp)
    held = next(s.object for s in task.plan if s.step == "grasp")
    mapping = fit_task_mapping(task, args.method, base)
    metrics, logs = simulate_task_trial(
        task,
        args.method,
        mapping,
        base=base,
        speed_scale=tp.operator_speed_scale,
        stiffness_scale=tp.operator_stiffness_scale,
    )
    labels = [g.label for g in plan_goals(task, method=args.method, base=base)]
    wp, t_wp = logs["operator_waypoint"][:, 0], logs["operator_waypoint_t"]
    k_place, k_carry = labels.index("place"), labels.index("carry")
    t_place = float(t_wp[np.argmax(wp >= k_place)])
    t_carry = float(t_wp[np.argmax(wp >= k_carry)])

    obj = f"remote_object_{held}_pose"
    R_WO = _R(_at(logs, obj, t_place)[3:])
    R_WE = _R(_at(logs, "remote_ee_pose", t_place)[3:])
    z = np.array([0.0, 0.0, 1.0])
    t_ee, X_ee = logs["remote_ee_pose_t"], logs["remote_ee_pose"]
    carry = (t_ee >= t_carry) & (t_ee < t_place)
    hand_tilts = [_tilt_deg(_R(q).matrix()[:, 2], z) for q in X_ee[carry, 3:]]
    turn = (_R(X_ee[carry][0, 3:]).inverse() @ _R(X_ee[carry][-1, 3:])).ToAngleAxis().angle()
    end = logs[obj][-1]
    print(
        f"{args.task} {args.method} trial {args.trial} (seed {args.seed}, operator speed "
        f"x{tp.operator_speed_scale:.2f}, stiffness x{tp.operator_stiffness_scale:.2f}), "
        f"held object {held!r}:\n"
        f"  place begins at {t_place:.2f} s; carry {t_carry:.2f}-{t_place:.2f} s: the remote "
        f"hand turns {np.rad2deg(turn):.1f} deg, tilts up to {max(hand_tilts):.1f} deg\n"
        f"  at the place: object {_tilt_deg(R_WO.matrix()[:, 2], z):.1f} deg from upright, "
        f"{_tilt_deg(R_WO.matrix()[:, 2], R_WE.matrix()[:, 2]):.1f} deg from the hand's axis\n"
        f"  at the end: object at z {end[2]:.4f} m, "
        f"{_tilt_deg(_R(end[3:]).matrix()[:, 2], z):.1f} deg from upright; success "
        f"{metrics['success']}, placement error {metrics['placement_error_m'] * 1e3:.1f} mm"
    )


if __name__ == "__main__":
    main()
