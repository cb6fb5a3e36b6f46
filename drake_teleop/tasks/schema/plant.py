"""A task's objects in a side's ``MultibodyPlant``: primitives, model files and valves,
welded or free.

:func:`add_task_objects` adds one side's objects to an unfinalized plant: a ``welded``
object's geometry on the body it stands on (the world's, or a free parent's), a ``free``
object as a floating body at its start pose (a primitive with the inertia of a solid of its
mass; a model file with its own), a ``valve`` through
:func:`~drake_teleop.world.valve_model.add_valve`. :class:`TaskObjectsExtension` does it
for each side of the bilateral diagram (a
:class:`~drake_teleop.world.world.SceneExtension`). A primitive's surface has the finger
pads' friction (1.0) and compliant hydroelastic properties, so that under a hydroelastic
contact model a pinch is a patch. ``servoed`` objects (moved by events) are not placed
yet.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    Box,
    Convex,
    Cylinder,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import SpatialInertia

from drake_teleop.tasks.schema.config import TaskConfig, TaskError, ValveTaskConfig
from drake_teleop.tasks.schema.geometry import object_transforms
from drake_teleop.tasks.schema.model_files import model_package_map, resolve_model_path
from drake_teleop.world.valve_model import add_valve
from drake_teleop.world.world import SceneExtension

__all__ = ["DEFAULT_COLOUR", "TaskObjects", "TaskObjectsExtension", "add_task_objects"]

#: The colour of a primitive that gives none (RGBA).
DEFAULT_COLOUR = (0.6, 0.6, 0.6, 1.0)
#: Friction of the primitives' surfaces (static, dynamic), as the world's boxes have.
_FRICTION = CoulombFriction(1.0, 1.0)


@dataclass
class TaskObjects:
    """What :func:`add_task_objects` added to a plant.

    Attributes:
        bodies: ``{object name: RigidBody}`` of the objects with a body of their own (free
            primitives; a model file's first body).
        frames: ``{object name: Frame}``: the object's frame ``O`` of those in ``bodies``
            (a primitive's body frame; a model file's ``__model__`` or first body frame).
        instances: ``{object name: ModelInstanceIndex}`` of model files and valves.
        valves: ``{object name: ValveHandles}``.
    """

    bodies: dict = field(default_factory=dict)
    frames: dict = field(default_factory=dict)
    instances: dict = field(default_factory=dict)
    valves: dict = field(default_factory=dict)


def _shape(model):
    if model.kind == "box":
        return Box(*model.size)
    if model.kind == "cylinder":
        return Cylinder(model.size[0], model.size[1])
    return Sphere(model.size[0])


def _collision_shape(model, label: str):
    """A primitive's collision shape. Boxes and cylinders collide as convex hulls of their
    corners (a cylinder's as a 32-gon prism): with point contact the Panda's fingers held a
    part modelled so and dropped the same part given as a ``Box`` (it turned about the
    pinch axis and fell)."""
    if model.kind == "box":
        h = 0.5 * np.asarray(model.size, dtype=float)
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        return Convex((corners * h).T, label)
    if model.kind == "cylinder":
        r, half = model.size[0], 0.5 * model.size[1]
        a = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
        ring = np.c_[r * np.cos(a), r * np.sin(a)]
        points = np.r_[np.c_[ring, np.full(32, -half)], np.c_[ring, np.full(32, half)]]
        return Convex(points.T, label)
    return Sphere(model.size[0])


def _proximity(model) -> ProximityProperties:
    """Friction, and compliant hydroelastic properties like the Panda's finger pads': where
    the diagram's contact model is hydroelastic, a pinch is a patch that resists the held
    object turning about the pinch axis (a point contact does not)."""
    props = ProximityProperties()
    AddContactMaterial(dissipation=5.0, point_stiffness=None, friction=_FRICTION, properties=props)
    hint = 0.25 * min(model.size) if model.kind != "box" else 0.01
    AddCompliantHydroelasticProperties(
        resolution_hint=hint, hydroelastic_modulus=1e7, properties=props
    )
    return props


def _inertia(model) -> SpatialInertia:
    m = model.mass_kg
    if model.kind == "box":
        return SpatialInertia.SolidBoxWithMass(m, *model.size)
    if model.kind == "cylinder":
        return SpatialInertia.SolidCylinderWithMass(m, model.size[0], model.size[1], [0, 0, 1])
    return SpatialInertia.SolidSphereWithMass(m, model.size[0])


def add_task_objects(
    plant, task: TaskConfig, side: str, base: Path | None = None, prefix: str = ""
) -> TaskObjects:
    """Add ``side``'s objects of ``task`` to the unfinalized ``plant``.

    Args:
        base: the folder ``file`` models' paths start from (the task file's folder).
        prefix: put before every body and model name (``"remote_"``), so the two sides'
            objects keep distinct names in one diagram.

    Raises:
        TaskError: a servoed object (not placed yet) or a model file Drake refuses.
    """
    sc = getattr(task, side)
    X_WO = object_transforms(task, side)
    objects = {o.name: o for o in sc.objects}
    params = (task.valve or ValveTaskConfig()).params
    out = TaskObjects()
    # Model files' instances are scoped by the side (``remote::part``); a valve's instance
    # takes the prefixed name itself.
    parser = Parser(plant, model_name_prefix=prefix.rstrip("_")) if prefix else Parser(plant)
    parser.package_map().AddMap(model_package_map())
    valve_parser = Parser(plant)

    def carrier(name: str):
        """The free ancestor a welded object rides on (``None``: the world)."""
        p = objects[name].parent
        while p:
            if objects[p].kind == "free":
                return p
            p = objects[p].parent
        return None

    # Free objects first: their welded children are fixed to their bodies.
    order = [o for o in sc.objects if o.kind == "free"]
    order += [o for o in sc.objects if o.kind != "free"]
    for o in order:
        i = sc.objects.index(o)
        what = f"{side}.objects[{i}]"
        if o.kind == "servoed":
            raise TaskError(f"{what}.kind: servoed objects are not placed in a plant yet")
        c = None if o.kind == "free" else carrier(o.name)
        if c is None:
            parent_frame, X_PO = plant.world_frame(), X_WO[o.name]
        else:
            parent_frame = out.frames[c]
            X_PO = X_WO[c].inverse().multiply(X_WO[o.name])
        name = f"{prefix}{o.name}"
        m = o.model
        if m.kind == "valve":
            out.valves[o.name] = add_valve(
                plant, valve_parser, name=name, X_WV=X_PO, params=params, parent_frame=parent_frame
            )
            out.instances[o.name] = out.valves[o.name].instance
        elif m.kind == "file":
            full = resolve_model_path(m.path, f"{what}.model.path", base)
            try:
                instances = parser.AddModels(str(full))
            except Exception as e:  # Drake's parser diagnostics
                raise TaskError(f"{what}.model.path: Drake cannot load {full}: {e}") from None
            instance = instances[0]
            out.instances[o.name] = instance
            body = plant.get_body(plant.GetBodyIndices(instance)[0])
            out.bodies[o.name] = body
            if plant.HasFrameNamed("__model__", instance):
                frame_O = plant.GetFrameByName("__model__", instance)
            else:
                frame_O = body.body_frame()
            out.frames[o.name] = frame_O
            if o.kind == "free":
                X_BO = frame_O.GetFixedPoseInBodyFrame()
                plant.SetDefaultFloatingBaseBodyPose(body, X_PO.multiply(X_BO.inverse()))
            else:
                plant.WeldFrames(parent_frame, frame_O, X_PO)
        else:
            shape = _shape(m)
            colour = np.array(m.colour if m.colour is not None else DEFAULT_COLOUR)
            if o.kind == "free":
                instance = plant.AddModelInstance(name)
                body = plant.AddRigidBody(name, instance, _inertia(m))
                out.bodies[o.name] = body
                out.frames[o.name] = body.body_frame()
                plant.SetDefaultFloatingBaseBodyPose(body, X_PO)
                target, X_BG = body, RigidTransform()
            else:
                target, X_BG = parent_frame.body(), parent_frame.GetFixedPoseInBodyFrame()
                X_BG = X_BG.multiply(X_PO)
            plant.RegisterCollisionGeometry(
                target, X_BG, _collision_shape(m, name), name, _proximity(m)
            )
            plant.RegisterVisualGeometry(target, X_BG, shape, name, colour)
    return out


class TaskObjectsExtension(SceneExtension):
    """Adds a task's objects to each side's world of the bilateral diagram.

    Attributes (after the diagram is built):
        added: ``{side: TaskObjects}``.
    """

    def __init__(self, task: TaskConfig, base: Path | None = None):
        self.task = task
        self.base = base
        self.added: dict = {}

    def add_to_plant(self, side: str, plant, side_config) -> None:
        """Add ``side``'s objects (names prefixed ``<side>_``)."""
        self.added[side] = add_task_objects(plant, self.task, side, self.base, f"{side}_")
