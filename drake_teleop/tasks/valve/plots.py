"""PNG figures of the valve experiment: Fig. 6 analog, valve angles, operator force.

Every function takes the per-trial arrays the valve runner saves (see
:func:`drake_teleop.tasks.valve.arrays.trial_arrays`): ``t`` (T,), ``p_local`` and
``p_remote`` (T, 3) end-effector positions, ``force`` (T, 3) operator force on the local
end effector, ``local_angles`` / ``remote_angles`` (T, n_valves) valve angles in radians
(``local_angles`` is all-NaN where the local valves were removed, as in the direct
baseline), and ``valve_local`` / ``valve_remote`` (n_valves, 3) grasp points.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_teleop.common.io import save_figure_atomic

VALVE_COLORS = ("tab:red", "tab:green", "tab:blue", "tab:orange", "tab:purple", "tab:brown")


def _plt():
    # Deferred: matplotlib (with its Agg backend) loads only when a figure is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _equal_axes(ax, pts: np.ndarray) -> None:
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    c, r = (lo + hi) / 2, (hi - lo).max() / 2 * 1.05
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def plot_workspace_mapping(
    path, arrays: dict, mapping, grid_lines: np.ndarray, title: str = ""
) -> Path:
    """Paper Fig. 6: local workspace with the cube grid, remote with the mapped grid.

    Args:
        path: PNG file to write.
        arrays: one trial's arrays (module docstring).
        mapping: the local -> remote mapping (its ``forward`` maps the grid).
        grid_lines: ``(L, K, 3)`` local grid lines (:func:`valve.cube_grid`).
        title: figure title.
    """
    plt = _plt()
    L, K, _ = grid_lines.shape
    mapped = mapping.forward(grid_lines.reshape(-1, 3), np.tile([1.0, 0, 0, 0], (L * K, 1)))[
        0
    ].reshape(L, K, 3)
    fig = plt.figure(figsize=(12, 5.5))
    for k, (side, grid, traj, valves) in enumerate(
        (
            ("local", grid_lines, arrays["p_local"], arrays["valve_local"]),
            ("remote", mapped, arrays["p_remote"], arrays["valve_remote"]),
        )
    ):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for line in grid:
            ax.plot(*line.T, color="0.6", lw=0.6)
        ax.plot(*traj.T, color="k", lw=1.2, label="end effector")
        for i, v in enumerate(valves):
            ax.scatter(
                *v,
                marker="s",
                s=60,
                color=VALVE_COLORS[i % len(VALVE_COLORS)],
                label=f"valve {i}",
                depthshade=False,
            )
        _equal_axes(ax, np.vstack([grid.reshape(-1, 3), traj, valves]))
        ax.set_title(f"{side} workspace" + (" (mapped grid)" if side == "remote" else ""))
        ax.view_init(elev=22, azim=-125)
        if k == 0:
            ax.legend(loc="upper left", fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_valve_angles(path, runs: dict[str, dict], threshold_deg: float = 85.0) -> Path:
    """Valve angles over time, one panel per method: remote solid, local dashed.

    Args:
        path: PNG file.
        runs: method name -> one trial's arrays.
        threshold_deg: the success line drawn on each panel.
    """
    plt = _plt()
    fig, axes = plt.subplots(
        len(runs), 1, figsize=(9, 2.6 * len(runs) + 0.4), sharex=False, squeeze=False
    )
    for ax, (method, a) in zip(axes[:, 0], runs.items(), strict=True):
        for i in range(a["remote_angles"].shape[1]):
            c = VALVE_COLORS[i % len(VALVE_COLORS)]
            ax.plot(
                a["t"], np.rad2deg(a["remote_angles"][:, i]), color=c, label=f"valve {i} remote"
            )
            if np.isfinite(a["local_angles"][:, i]).any():
                ax.plot(
                    a["t"],
                    np.rad2deg(a["local_angles"][:, i]),
                    color=c,
                    ls="--",
                    label=f"valve {i} local",
                )
        ax.axhline(threshold_deg, color="0.5", lw=0.8, ls=":")
        ax.set_ylabel("angle (deg)")
        ax.set_title(method)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(ncol=4, fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return _save(fig, path)


def plot_operator_force(path, runs: dict[str, dict]) -> Path:
    """Norm of the operator's force on the local end effector over time, per method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.6))
    for method, a in runs.items():
        f = np.linalg.norm(a["force"], axis=1)
        ax.plot(a["t"], f, lw=0.9, label=f"{method} (mean {f.mean():.2f} N)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|operator force| (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path) -> Path:
    # Deferred: matplotlib (with its Agg backend) loads only when a figure is drawn.
    import matplotlib.pyplot as plt

    path = save_figure_atomic(fig, path, dpi=110)

    plt.close(fig)
    return path
