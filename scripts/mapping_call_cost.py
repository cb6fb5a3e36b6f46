"""What one mapping evaluation of the valve loop costs (BENCHMARKS.md).

    OMP_NUM_THREADS=1 python scripts/mapping_call_cost.py [METHOD ...]

The mapping systems call ``forward_with_velocity`` (local side) and
``backward_with_velocity`` (remote side) once per 100 Hz sample, one pose at a time. For
each method's mapping of trial 0 of seed 0 (default scene, the NN from the cache) this
times 500 single-pose calls at different poses near the valves, after 50 warm-up calls,
and prints the best of 7 rounds in microseconds per call.
"""

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def _per_call_us(fn, poses, rounds: int = 7) -> float:
    P, Q, V, W = poses
    for i in range(50):
        fn(P[i], Q[i], V[i], W[i])
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for i in range(len(P)):
            fn(P[i], Q[i], V[i], W[i])
        best = min(best, (time.perf_counter() - t0) / len(P))
    return best * 1e6


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("methods", nargs="*", default=["iterative", "nn", "direct"])
    args = ap.parse_args(argv)
    bad = sorted(set(args.methods) - {"iterative", "nn", "direct"})
    if bad:
        ap.error(f"unknown method {bad[0]!r} (iterative, nn, direct)")
    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    rng = np.random.default_rng(1)
    P = rng.uniform([0.3, -0.3, 0.2], [0.7, 0.3, 0.6], (500, 3))
    Q = rng.standard_normal((500, 4))
    Q /= np.linalg.norm(Q, axis=1, keepdims=True)
    V, W = 0.1 * rng.standard_normal((2, 500, 3))
    for method in args.methods:
        mapping, _ = valve_fits.fit_mapping(method, valve_trials.perturb_scene(scene, trial))
        fwd = _per_call_us(mapping.forward_with_velocity, (P, Q, V, W))
        bwd = _per_call_us(mapping.backward_with_velocity, (P, Q, V, W))
        print(
            f"{method:9s} forward_with_velocity {fwd:6.1f} us   "
            f"backward_with_velocity {bwd:6.1f} us"
        )


if __name__ == "__main__":
    main()
