"""Iterative re-fit on the two refit workers: a thread vs a worker process (BENCHMARKS.md).

Fits the iterative mapping on the `moving` scene's moved remote grasps 20 times on each
worker (no simulation running) and prints the fit's own time and the time from the
request to the result in hand, median and max.

    python scripts/refit_worker_bench.py
"""

import time

import numpy as np

from drake_teleop.refit.refit_worker import (
    RefitJob,
    RefitProcessPool,
)
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.fits import RefitFunction
from drake_teleop.tasks.valve.scene.geometry import (
    grasp_poses,
    grasp_transforms,
    transforms_to_poses,
)


def main(n: int = 20) -> None:
    scene = valve_scene.load_scene("moving")
    local, remote = grasp_poses(scene)
    moved = transforms_to_poses(grasp_transforms(scene, "remote", t=100.0))
    fit = RefitFunction("iterative")
    m0 = fit(local, remote, None)
    pool = RefitProcessPool()
    try:
        t0 = time.perf_counter()
        pool.start(warm_up=(fit, local, remote, m0))
        job = RefitJob(fit, local, moved, m0, 0.0, estimates=(local, moved), pool=pool)
        job.wait()
        print(f"process start + warm-up + first fit: {time.perf_counter() - t0:.2f} s")
        res = {"thread": [], "process": []}
        for _ in range(n):
            for worker in res:
                job = RefitJob(
                    fit,
                    local,
                    moved,
                    m0,
                    0.0,
                    estimates=(local, moved),
                    pool=None if worker == "thread" else pool,
                    pass_stop=True,
                )
                job.wait()
                res[worker].append((job.fit_wall_s * 1e3, job.wait_wall_s * 1e3))
    finally:
        pool.shutdown()
    for worker, v in res.items():
        v = np.array(v)
        print(
            f"{worker}: fit median {np.median(v[:, 0]):.2f} max {v[:, 0].max():.2f} ms; "
            f"request -> result median {np.median(v[:, 1]):.2f} max {v[:, 1].max():.2f} ms"
        )


if __name__ == "__main__":
    main()
