"""One side's world of the bilateral diagram: a plant with its robot, table, boxes, valves
(on a moving block where a scene moves one), finalized; the hook that adds more to it
(:class:`SceneExtension`); and a side's end-effector pose."""

from collections.abc import Sequence

import numpy as np
from pydrake.geometry import Box, CollisionFilterDeclaration, GeometrySet
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from drake_teleop.robots import (
    add_robot,
    end_effector_pose,
)
from drake_teleop.world.moving_box import add_moving_box
from drake_teleop.world.valve_model import add_valve
from drake_teleop.world.world_config import (
    BoxConfig,
    SideConfig,
)


class SceneExtension:
    """A hook to add more to each world (e.g. the valve experiment's replay recorder):
    subclass and override. Valves belong in :attr:`SideConfig.valves`, not here.

    ``add_to_plant`` runs before the side's plant is finalized (:func:`add_world`),
    ``connect`` after every standard system of that side is in the builder (add systems,
    connect them, add loggers to ``loggers``: the bilateral diagram's ``logs_to_dict``
    returns them too).
    """

    def add_to_plant(self, side: str, plant, side_config: SideConfig) -> None:
        """Add bodies/joints/geometry to ``plant`` (unfinalized)."""

    def connect(self, side: str, builder: DiagramBuilder, plant, loggers: dict) -> None:
        """Add and connect systems for the finalized ``plant``."""


def _box_geometry(plant, box: BoxConfig, name: str):
    """Registers ``box`` on the world body; returns its collision geometry id."""
    X = box.pose.transform()
    shape = Box(*box.size)
    world = plant.world_body()
    geometry_id = plant.RegisterCollisionGeometry(world, X, shape, name, CoulombFriction(0.8, 0.6))
    plant.RegisterVisualGeometry(world, X, shape, name, np.array([0.55, 0.45, 0.35, 1.0]))
    return geometry_id


def add_world(
    builder,
    plant_config: MultibodyPlantConfig,
    side: str,
    cfg: SideConfig,
    *,
    finger: float,
    extensions: Sequence[SceneExtension] = (),
):
    """Adds ``side``'s world (a plant and scene graph named ``<side>_plant`` and
    ``<side>_scene_graph``) to ``builder`` and finalizes the plant.

    Args:
        plant_config: the plant's step and contact model.
        side: ``"local"`` or ``"remote"``, the prefix of the plant's model instances.
        cfg: the side: its robot at its base and start posture, table, boxes, valves and
            moving block.
        finger: each finger's start position (m), for a robot with a hand.
        extensions: each one's ``add_to_plant`` runs before the plant is finalized.

    Returns:
        ``(plant, scene_graph, robot, valves)``: the robot's
        :class:`~drake_teleop.robots.RobotHandles` and the valves'
        :class:`~drake_teleop.world.valve_model.ValveHandles`.
    """
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    plant.set_name(f"{side}_plant")
    scene_graph.set_name(f"{side}_scene_graph")
    q0 = cfg.initial_q()
    if cfg.robot.gripper == "panda_hand":
        q0 += [finger, finger]
    robot = add_robot(plant, cfg.robot, name_prefix=side, X_WB=cfg.base.transform(), q0=q0)
    boxes = []
    if cfg.with_table:
        boxes.append(_box_geometry(plant, cfg.table, cfg.table.name or "table"))
    for i, box in enumerate(cfg.obstacles):
        boxes.append(_box_geometry(plant, box, box.name or f"box{i}"))
    moving = None
    if cfg.moving_box:
        mb = cfg.moving_box[0]
        moving = add_moving_box(plant, mb, f"{side}_{mb.box.name or 'moving_box'}")
        # It slides over the table and the fixed boxes: no friction from them.
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(
                GeometrySet(boxes), GeometrySet([moving.geometry_id])
            )
        )
    valves = []
    for i, v in enumerate(cfg.valves):
        X, parent = v.pose.transform(), None
        if v.on_moving_box:
            X, parent = moving.X_WC0.inverse().multiply(X), moving.body.body_frame()
        valves.append(
            add_valve(
                plant,
                name=f"{side}_{v.name or f'valve{i}'}",
                X_WV=X,
                params=v.params,
                parent_frame=parent,
            )
        )
    if moving is not None:
        boxes.append(moving.geometry_id)
    if valves and boxes:
        # A valve stands on world-fixed scenery (the valve experiment's block is an
        # obstacle box); its stem passes through a hole the box geometry does not model,
        # and a tilted valve's hub dips into the surface it is mounted on. So the moving
        # parts (hub and bar) never collide with the table or obstacles; the gripper's
        # fingers, which turn them, still do.
        handles = plant.CollectRegisteredGeometries(
            [plant.GetBodyByName("valve_handle", v.instance) for v in valves]
        )
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(GeometrySet(boxes), handles)
        )
    for ext in extensions:
        ext.add_to_plant(side, plant, cfg)
    plant.Finalize()
    return plant, scene_graph, robot, valves


def ee_pose(side_config: SideConfig) -> RigidTransform:
    """``X_WE`` of a side's end effector (for a hand, its tool centre point) at its ``q0``."""
    return end_effector_pose(
        side_config.robot, X_WB=side_config.base.transform(), q0=side_config.initial_q()
    )


__all__ = ["SceneExtension", "add_world", "ee_pose"]
