"""Checks of a task's model files: parsed by Drake into a scratch plant before anything runs.

:func:`inspect_model` resolves a ``file`` model's path (relative to the task file, or a
``package://`` URL of a package Drake knows here), parses it with Drake's ``Parser`` into a
scratch ``MultibodyPlant`` (so a missing mesh or a malformed file is named now, not when a
runner builds its diagram), and reports the frames the model has and how many collision
geometries it brings. For a ``free`` object every link must state its inertia: SDFormat and
URDF give a link without an ``<inertial>`` a default mass (SDFormat: 1 kg, a unit inertia)
that nobody chose, so the XML is read for it.
"""

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from drake_teleop.common.config_io import one_line
from drake_teleop.common.models import add_model_package
from drake_teleop.tasks.schema.config import TaskError

__all__ = ["ModelInfo", "inspect_model", "model_package_map", "resolve_model_path"]


@dataclass
class ModelInfo:
    """What a model file holds.

    Attributes:
        path: the file, resolved.
        frames: the names of its frames (links, SDFormat ``<frame>`` elements,
            ``__model__``).
        bodies: the names of its bodies.
        collision_geometries: how many collision geometries its bodies have.
        masses_kg: each body's mass, as Drake parsed it.
        frame_poses: ``X_OM`` of each frame ``M`` of the model, in the model's frame ``O``
            (SDFormat's ``__model__``, else the first body's frame) at the model's default
            configuration (``RigidTransform`` values).
    """

    path: Path
    frames: set
    bodies: list
    collision_geometries: int
    masses_kg: dict
    frame_poses: dict


def model_package_map():
    """A package map of the packages a model file's ``package://`` URL may name here (our
    ``drake_teleop_models``; not Drake's remote ``drake_models``, which downloads)."""
    from pydrake.multibody.parsing import PackageMap

    package_map = PackageMap.MakeEmpty()
    add_model_package(package_map)
    return package_map


def resolve_model_path(path: str, what: str, base: Path | None) -> Path:
    """The file a model's ``path`` names: relative to ``base`` (the task file's folder;
    ``None``: the current directory), or a ``package://NAME/PATH`` URL.

    Raises:
        TaskError: ``<what>: ...``: an unknown package or no such file.
    """
    if path.startswith("package://"):
        name, _, rest = path[len("package://") :].partition("/")
        package_map = model_package_map()
        if not package_map.Contains(name):
            raise TaskError(
                f"{what}: unknown package {name!r} in {path!r}; known: "
                f"{sorted(package_map.GetPackageNames())}"
            )
        full = Path(package_map.GetPath(name)) / rest
    else:
        full = Path(path) if base is None else Path(base) / path
    if not full.is_file():
        raise TaskError(f"{what}: no model file at {full}")
    return full


def _links_without_inertia(path: Path) -> list[str]:
    """Names of the links of an SDFormat or URDF file with no ``<inertial>`` holding both a
    ``<mass>`` and an ``<inertia>``."""
    if path.suffix.lower() == ".obj":
        return []
    root = ET.parse(path).getroot()
    missing = []
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None or inertial.find("mass") is None or inertial.find("inertia") is None:
            missing.append(link.get("name", "?"))
    return missing


def inspect_model(path: str, what: str, base: Path | None, *, free: bool) -> ModelInfo:
    """Parse a ``file`` model into a scratch plant and check what a task needs of it.

    Args:
        path: the model's ``path`` field.
        what: the field's path in the task (``local.objects[2].model``), for the messages.
        base: the task file's folder.
        free: the object is ``free`` (a floating body): every link must state its inertia
            and the model must bring collision geometry (or nothing could grasp it).

    Raises:
        TaskError: one line naming ``<what>.path``: no such file, not parseable, a link
            without inertia, no collision geometry.
    """
    from pydrake.geometry import SceneGraph
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    full = resolve_model_path(path, f"{what}.path", base)
    try:
        missing = _links_without_inertia(full)
    except ET.ParseError as e:
        raise TaskError(f"{what}.path: {full} is not valid XML: {e}") from None
    if free and missing:
        raise TaskError(
            f"{what}.path: {full}: link {missing[0]!r} has no <inertial> with a <mass> and an "
            "<inertia>; a free object needs every link's mass and inertia"
        )
    plant = MultibodyPlant(0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant)
    parser.package_map().AddMap(model_package_map())
    try:
        instances = parser.AddModels(str(full))
    except Exception as e:  # Drake raises RuntimeError with the parser's diagnostics
        raise TaskError(f"{what}.path: Drake cannot load {full}: {one_line(e)}") from None
    frames, bodies, n_collision, masses = set(), [], 0, {}
    for instance in instances:
        for i in plant.GetFrameIndices(instance):
            frames.add(plant.get_frame(i).name())
        for b in plant.GetBodyIndices(instance):
            body = plant.get_body(b)
            bodies.append(body.name())
            masses[body.name()] = body.default_mass()
            n_collision += len(plant.GetCollisionGeometriesForBody(body))
    frame_poses = {}
    if bodies:
        plant.Finalize()
        context = plant.CreateDefaultContext()
        instance = instances[0]
        if plant.HasFrameNamed("__model__", instance):
            frame_O = plant.GetFrameByName("__model__", instance)
        else:
            frame_O = plant.get_body(plant.GetBodyIndices(instance)[0]).body_frame()
        for instance in instances:
            for i in plant.GetFrameIndices(instance):
                frame = plant.get_frame(i)
                frame_poses[frame.name()] = plant.CalcRelativeTransform(context, frame_O, frame)
    if free and n_collision == 0:
        raise TaskError(
            f"{what}.path: {full} has no collision geometry; a free object is grasped by "
            "its collision geometry"
        )
    if free and len(bodies) != 1:
        raise TaskError(
            f"{what}.path: {full} has {len(bodies)} bodies ({bodies}); a free object is one "
            "rigid body"
        )
    return ModelInfo(full, frames, bodies, n_collision, masses, frame_poses)
