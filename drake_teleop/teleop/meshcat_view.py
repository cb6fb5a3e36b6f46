"""Both worlds in one Meshcat view: the remote world beside the local one, a camera that
frames both, and the mapped workspace grid."""

import numpy as np
from pydrake.geometry import Meshcat, Rgba
from pydrake.math import RigidTransform

#: Meshcat path of the workspace grids (outside ``drake/``, which the visualizers own).
GRID_PATH = "workspace_grid"


def place_worlds(meshcat: Meshcat, config) -> None:
    """Draws the remote world at ``config.meshcat_offset`` and frames both worlds.

    ``MeshcatVisualizer`` deletes its whole prefix (``drake/remote``, transform included)
    when a simulation initializes, so call this again after ``Simulator.Initialize()``
    (:meth:`BilateralTeleopDiagram.create_simulator` does).

    Args:
        meshcat: the Meshcat both worlds are drawn in.
        config: the :class:`~drake_teleop.teleop.bilateral_config.BilateralTeleopConfig`.
    """
    offset = np.asarray(config.meshcat_offset, dtype=float)
    meshcat.SetTransform("drake/remote", RigidTransform(offset))
    camera, target = camera_framing(config)
    meshcat.SetCameraPose(camera, target)


def camera_framing(config) -> tuple[np.ndarray, np.ndarray]:
    """``(p_WC, p_WT)``: a camera in front of both robots, looking at the midpoint of their
    workspaces, far enough back that both worlds fit the view.

    The robots reach along their bases' +x, so the camera stands on that side of the line
    joining the two bases, raised to look slightly down.
    """
    p_local = config.local.base.transform().translation()
    p_remote = config.remote.base.transform().translation() + np.asarray(config.meshcat_offset)
    # Each robot's workspace centre: 0.45 m in front of its base, 0.3 m up.
    ahead = np.array([0.45, 0.0, 0.3])
    target = 0.5 * (p_local + p_remote) + ahead
    across = p_remote - p_local
    across[2] = 0.0
    span = float(np.linalg.norm(across))
    if span < 1e-6:  # worlds on top of each other: look from the front
        side = np.array([1.0, 0.0, 0.0])
    else:
        side = np.cross([0.0, 0.0, 1.0], across / span)
        if side[0] < 0:
            side = -side
    # Meshcat's camera sees 75 degrees vertically: at this distance both worlds fill
    # most of a wide window.
    distance = 0.55 * span + 0.7
    camera = target + distance * side + np.array([0.0, 0.0, 0.7 * distance])
    return camera, target


def draw_workspace_grid(meshcat: Meshcat, grid: np.ndarray, mapping, config) -> None:
    """Draws a local grid (pale blue) in the local world and its image under ``mapping``
    (pale orange) in the remote world: how the mapping bends the workspace.

    Args:
        meshcat: where to draw.
        grid: ``(L, K, 3)`` polylines in the local world (e.g.
            :func:`~drake_teleop.tasks.valve.scene.geometry.cube_grid`).
        mapping: the local -> remote mapping.
        config: the bilateral config (for ``meshcat_offset``).
    """
    grid = np.asarray(grid, dtype=float)
    L, K, _ = grid.shape
    q = np.tile([1.0, 0.0, 0.0, 0.0], (L * K, 1))
    mapped, _ = mapping.forward(grid.reshape(-1, 3), q)
    mapped = mapped.reshape(L, K, 3) + np.asarray(config.meshcat_offset, dtype=float)
    for name, lines, color in (
        # Pale (mixed with the background) rather than transparent: Meshcat draws lines
        # opaque whatever their alpha.
        ("local", grid, Rgba(0.6, 0.7, 0.95, 1.0)),
        ("remote", mapped, Rgba(0.97, 0.75, 0.55, 1.0)),
    ):
        start = lines[:, :-1].reshape(-1, 3).T
        end = lines[:, 1:].reshape(-1, 3).T
        meshcat.SetLineSegments(f"{GRID_PATH}/{name}", start, end, 1.0, color)


__all__ = ["GRID_PATH", "camera_framing", "draw_workspace_grid", "place_worlds"]
