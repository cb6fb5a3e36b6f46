"""PNG figures of the 2D toy scene like the paper's Fig. 4.

The local panel shows a regular grid, the local objects and horizontal (identity) arrows at
the grid points; a method's panel shows the same grid lines pushed through ``phi_x``, the
arrows turned by ``g(x)`` at the mapped grid points, and the remote objects. Red arrows are
the objects' own orientations (their x axes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_teleop.common.io import save_figure_atomic
from drake_teleop.mappings import quaternion as quat
from drake_teleop.tasks.toy2d.scene import (
    WORKSPACE,
    placed_outline,
    toy_objects,
    toy_poses,
)

OBJECT_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown")


def _plt():
    # Deferred: matplotlib (with its Agg backend) loads only when a figure is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def grid_lines(lines: int = 21, samples: int = 201, margin: float = 0.1):
    """Polylines ``(2 * lines, samples, 2)`` of a square grid over the toy workspace."""
    (x0, x1), (y0, y1) = WORKSPACE
    xs = np.linspace(x0 - margin, x1 + margin, lines)
    ys = np.linspace(y0 - margin, y1 + margin, lines)
    tx = np.linspace(x0 - margin, x1 + margin, samples)
    ty = np.linspace(y0 - margin, y1 + margin, samples)
    vert = [np.stack([np.full(samples, x), ty], 1) for x in xs]
    horz = [
        np.stack(
            [
                tx,
                np.full(samples, y),
            ],
            1,
        )
        for y in ys
    ]
    return np.array(vert + horz)


def arrow_points(per_axis: int = 11):
    """Grid points ``(per_axis**2, 2)`` where orientation arrows are drawn."""
    (x0, x1), (y0, y1) = WORKSPACE
    g = np.stack(np.meshgrid(np.linspace(x0, x1, per_axis), np.linspace(y0, y1, per_axis)), -1)
    return g.reshape(-1, 2)


def _x_axis(q):
    return quat.rotate(q, np.array([1.0, 0.0, 0.0]))[..., :2]


def draw_workspace(ax, mapping=None, *, title: str = "", fit_points=None, arrow_len: float = 0.045):
    """Draw one panel: the local workspace (``mapping is None``) or its image under
    ``mapping`` with the remote objects.

    Args:
        ax: a matplotlib Axes.
        mapping: a fitted 2D ``Mapping`` or ``None``.
        title: panel title.
        fit_points: optional ``(N, 2)`` points to mark (the fitted points on that side).
        arrow_len: arrow length in metres.
    """
    lines = grid_lines()
    pts = arrow_points()
    ident = np.tile(quat.IDENTITY, (len(pts), 1))
    side = "local" if mapping is None else "remote"
    if mapping is not None:
        flat = lines.reshape(-1, 2)
        lines = mapping.forward(flat, np.tile(quat.IDENTITY, (len(flat), 1)))[0].reshape(
            lines.shape
        )
        pts, q = mapping.forward(pts, ident)
    else:
        q = ident
    for ln in lines:
        ax.plot(ln[:, 0], ln[:, 1], color="0.75", lw=0.6, zorder=1)
    d = _x_axis(q) * arrow_len
    ax.quiver(
        pts[:, 0],
        pts[:, 1],
        d[:, 0],
        d[:, 1],
        color="0.45",
        angles="xy",
        scale_units="xy",
        scale=1,
        width=0.004,
        zorder=2,
    )
    for k, obj in enumerate(toy_objects()):
        o = placed_outline(obj, side)
        if obj.closed:
            o = np.vstack([o, o[:1]])
        color = OBJECT_COLORS[k % len(OBJECT_COLORS)]
        ax.plot(o[:, 0], o[:, 1], color=color, lw=2, zorder=3)
        xy = obj.local_xy if side == "local" else obj.remote_xy
        yaw = obj.local_yaw if side == "local" else obj.remote_yaw
        ax.quiver(
            [xy[0]],
            [xy[1]],
            [1.6 * arrow_len * np.cos(yaw)],
            [1.6 * arrow_len * np.sin(yaw)],
            color="red",
            angles="xy",
            scale_units="xy",
            scale=1,
            width=0.007,
            zorder=4,
        )
    if fit_points is not None:
        fp = np.asarray(fit_points)
        ax.plot(fp[:, 0], fp[:, 1], "k.", ms=2, zorder=5)
    (x0, x1), (y0, y1) = WORKSPACE
    ax.set_xlim(x0 - 0.1, x1 + 0.1)
    ax.set_ylim(y0 - 0.1, y1 + 0.1)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.tick_params(labelsize=7)


def plot_fig4(
    mappings: dict[int, dict[str, object]], path, *, labels=None, overwrite: bool = False
) -> Path:
    """Write the Fig. 4 analog: one column per N_s, rows local / each method.

    Args:
        mappings: ``{ns: {method: mapping}}``.
        path: PNG file to write.
        labels: ``{method: row label}``.
        overwrite: replace an existing file.

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    labels = labels or {}
    ns_list = sorted(mappings)
    methods = []
    for ns in ns_list:
        methods += [m for m in mappings[ns] if m not in methods]
    plt = _plt()
    fig, axes = plt.subplots(
        1 + len(methods),
        len(ns_list),
        figsize=(3.6 * len(ns_list), 3.6 * (1 + len(methods))),
        squeeze=False,
    )
    for j, ns in enumerate(ns_list):
        local, remote, _ = toy_poses(ns)
        draw_workspace(
            axes[0, j],
            None,
            title=f"Original (local), $N_s$ = {ns}",
            fit_points=local.positions if 1 < ns <= 20 else None,
        )
        for i, method in enumerate(methods, start=1):
            m = mappings[ns].get(method)
            if m is None:
                axes[i, j].axis("off")
                continue
            draw_workspace(
                axes[i, j],
                m,
                title=f"{labels.get(method, method)}, $N_s$ = {ns}",
                fit_points=remote.positions if 1 < ns <= 20 else None,
            )
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
    return path
