"""The impedance controller's pydrake calls inside a trial and in a hot loop (BENCHMARKS.md).

    OMP_NUM_THREADS=1 python scripts/kinematics_cost.py METHOD [--seconds 6]

Times each step of ``CartesianImpedanceController``'s kinematics cache calc (state input
``Eval``, state set, pose, Jacobian, bias term, gravity, the numpy rest) with
``time.perf_counter`` in both controllers through the first SECONDS of trial 0 of seed 0,
then the same calls 20000 times in a row on one controller's own plant context and state.
Both are the same floats as the controller's own calc; prints microseconds per call.
"""

import argparse
import collections
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

_STEPS = ("state Eval", "state set", "pose", "Jacobian", "bias term", "gravity", "numpy rest")


def _timed_kinematics(acc, captured):
    """A drop-in for ``CartesianImpedanceController._calc_kinematics`` that adds each
    part's seconds to ``acc`` and keeps the last plant context and state in ``captured``."""
    from pydrake.multibody.tree import JacobianWrtVariable

    zero3 = np.zeros(3)
    clock = time.perf_counter

    def calc(self, context, value):
        t = [clock()]
        k = value.get_mutable_value()
        x = self._state_in.Eval(context)
        t.append(clock())
        plant, ctx, cols = self._plant, k.plant_context, self._v_cols
        plant.SetPositionsAndVelocities(ctx, self._instance, x)
        t.append(clock())
        X_WE = self._frame.CalcPoseInWorld(ctx)
        t.append(clock())
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._frame, zero3, self._world, self._world
        )[:, cols]
        t.append(clock())
        bias = plant.CalcBiasTerm(ctx)
        t.append(clock())
        gravity = plant.CalcGravityGeneralizedForces(ctx)
        t.append(clock())
        k.comp = (bias - gravity)[cols]
        k.q, k.v = x[: self._n], x[self._n :]
        k.pose[:3] = X_WE.translation()
        k.pose[3:] = X_WE.rotation().ToQuaternion().wxyz()
        k.V = J @ k.v
        k.J = J
        t.append(clock())
        for name, a, b in zip(_STEPS, t[:-1], t[1:], strict=True):
            acc[name] += b - a
        acc["calls"] += 1
        captured.update(system=self, ctx=ctx, x=np.array(x))

    return calc


def _hot_loop(system, ctx, x, n=20000) -> dict:
    """Microseconds per call of the same pydrake calls, ``n`` times in a row."""
    from pydrake.multibody.tree import JacobianWrtVariable

    plant, frame, world, inst = system._plant, system._frame, system._world, system._instance
    zero3 = np.zeros(3)
    calls = {
        "state set": lambda: plant.SetPositionsAndVelocities(ctx, inst, x),
        "pose": lambda: frame.CalcPoseInWorld(ctx),
        "Jacobian": lambda: plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, frame, zero3, world, world
        ),
        "bias term": lambda: plant.CalcBiasTerm(ctx),
        "gravity": lambda: plant.CalcGravityGeneralizedForces(ctx),
    }

    def whole():
        for f in calls.values():
            f()

    out = {}
    for name, f in (*calls.items(), ("the five in a row", whole)):
        t = time.process_time()
        for _ in range(n):
            f()
        out[name] = (time.process_time() - t) / n * 1e6
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", choices=["iterative", "nn", "direct"])
    ap.add_argument("--seconds", type=float, default=6.0, help="simulated seconds")
    args = ap.parse_args(argv)
    if not args.seconds > 0:
        ap.error(f"--seconds must be > 0, got {args.seconds}")
    from drake_teleop.control import impedance
    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.experiment_config import (
        SceneChoiceConfig,
        ValveExperimentConfig,
    )
    from drake_teleop.tasks.valve.trial import run_trial

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    mapping, info = valve_fits.fit_mapping(args.method, valve_trials.perturb_scene(scene, trial))
    kw = dict(mapping=mapping, fit_info=info)
    one_valve = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1))
    run_trial(scene, args.method, trial, one_valve, t_max=0.5, **kw)  # warm-up
    acc, captured = collections.defaultdict(float), {}
    impedance.CartesianImpedanceController._calc_kinematics = _timed_kinematics(acc, captured)
    run_trial(scene, args.method, trial, t_max=args.seconds, **kw)
    n = acc.pop("calls")
    print(f"{args.method}: {n:.0f} kinematics calcs in {args.seconds} simulated s")
    print("  in the trial (us per call):")
    for name in _STEPS:
        print(f"    {acc[name] / n * 1e6:7.2f}  {name}")
    print(f"    {sum(acc.values()) / n * 1e6:7.2f}  all")
    print("  the same calls in a hot loop (us per call):")
    for name, us in _hot_loop(captured["system"], captured["ctx"], captured["x"]).items():
        print(f"    {us:7.2f}  {name}")


if __name__ == "__main__":
    main()
