"""The valve runner's reading of a task file: :func:`scene_from_task` and its inverse.

The valve experiment runs a :class:`~drake_teleop.tasks.valve.scene.config.ValveSceneConfig`;
a task file (:mod:`drake_teleop.tasks.schema`) describes the same scene as objects, frames,
a plan and success predicates. :func:`scene_from_task` converts a task of the valve kind
and refuses, naming the field, what the valve runner cannot do:

- each side holds one ``box`` object (the block: ``welded``, or ``servoed`` when events
  move it) and ``valve`` objects ``welded`` to it, the same valve names on both sides;
- no frames besides the valves' own ``VALVE.grasp``;
- the plan, per valve in the order they are turned: ``reach`` the grasp frame backed off
  along its approach axis (``offset: [0, 0, -d]``, the pre-grasp), ``reach`` the grasp
  frame, ``grasp`` the valve, ``turn`` it, ``release``, ``reach`` the pre-grasp again (the
  retreat), then any ``via`` steps; every valve once, one ``d`` and one turn angle for all;
- success: every remote valve ``turned`` at least
  :data:`~drake_teleop.tasks.valve.metrics.SUCCESS_ANGLE_DEG` (what the runner counts);
- events move a block in its horizontal plane.

:func:`task_from_scene` writes a scene as such a task (the shipped valve task files are its
output, commented by hand).
"""

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.tasks.schema.config import (
    EVENT_SIDES,
    EventConfig,
    ModelConfig,
    ObjectConfig,
    SideConfig,
    StepConfig,
    SuccessConfig,
    TaskConfig,
    TaskError,
    ValveTaskConfig,
    valve_grasp_frame,
)
from drake_teleop.tasks.valve.metrics import SUCCESS_ANGLE_DEG
from drake_teleop.tasks.valve.scene.config import (
    SceneEventConfig,
    ValvePoseConfig,
    ValveSceneConfig,
    ValveSideConfig,
    ViaPointConfig,
)
from drake_teleop.world.valve_model import ValveParams

__all__ = ["BLOCK_OBJECT", "scene_from_task", "task_from_scene", "valve_object"]

#: The block's object name in the task files :func:`task_from_scene` writes.
BLOCK_OBJECT = "block"


def valve_object(i: int) -> str:
    """The object name of valve ``i`` in the task files :func:`task_from_scene` writes."""
    return f"valve{i}"


def _pose(p: PoseConfig) -> PoseConfig:
    return PoseConfig([float(x) for x in p.xyz], [float(x) for x in p.rpy_deg])


def _valve_plan(name: str, pregrasp_m: float, turn_deg: float) -> list[StepConfig]:
    """The valve runner's steps for one valve (without the via steps after it)."""
    frame = valve_grasp_frame(name)
    back = [0.0, 0.0, -float(pregrasp_m)]
    return [
        StepConfig(step="reach", frame=frame, offset=list(back)),
        StepConfig(step="reach", frame=frame),
        StepConfig(step="grasp", object=name),
        StepConfig(step="turn", object=name, degrees=float(turn_deg)),
        StepConfig(step="release"),
        StepConfig(step="reach", frame=frame, offset=list(back)),
    ]


def task_from_scene(scene: ValveSceneConfig, name: str | None = None) -> TaskConfig:
    """``scene`` as a task: the block and its valves as objects, the runner's plan as steps,
    its success criterion as predicates (:func:`scene_from_task` gives ``scene`` back)."""
    task = TaskConfig(name=scene.name if name is None else name)
    moving = {e.side for e in scene.events}
    for side in EVENT_SIDES:
        sc = getattr(scene, side)
        objects = [
            ObjectConfig(
                name=BLOCK_OBJECT,
                model=ModelConfig(kind="box", size=[float(x) for x in sc.block_size]),
                pose=_pose(sc.block),
                kind="servoed" if side in moving else "welded",
            )
        ]
        for i, v in enumerate(sc.valves):
            objects.append(
                ObjectConfig(
                    name=valve_object(i),
                    model=ModelConfig(kind="valve", handle_deg=float(v.handle_deg)),
                    pose=PoseConfig([float(x) for x in v.xyz], [float(x) for x in v.rpy_deg]),
                    parent=BLOCK_OBJECT,
                    kind="welded",
                )
            )
        setattr(task, side, SideConfig(base=_pose(sc.base), objects=objects))
    for i in range(len(scene.local.valves)):
        task.plan += _valve_plan(valve_object(i), scene.pregrasp_distance, scene.turn_deg)
        for v in scene.via_points:
            if v.after_valve == i:
                task.plan.append(StepConfig(step="via", local=list(v.local), remote=list(v.remote)))
    task.success = [
        SuccessConfig(check="turned", object=valve_object(i), at_least_deg=SUCCESS_ANGLE_DEG)
        for i in range(len(scene.remote.valves))
    ]
    task.events = [
        EventConfig(
            time_s=e.time_s,
            side=e.side,
            object=BLOCK_OBJECT,
            duration_s=e.duration_s,
            move=_pose(e.block),
        )
        for e in scene.events
    ]
    if scene.valve != ValveParams() or scene.fit_points != "grasp":
        task.valve = ValveTaskConfig(params=scene.valve, fit_points=scene.fit_points)
    return task


def _step_text(s: StepConfig) -> str:
    """A step in the task file's words (its fields given), for the messages."""
    fields = [f"step: {s.step}"]
    for f in ("frame", "offset", "object", "degrees", "height_m", "local", "remote"):
        v = getattr(s, f)
        if v is not None:
            fields.append(f"{f}: {v}")
    if s.duration_s is not None:
        fields.append(f"duration_s: {s.duration_s}")
    return "{" + ", ".join(fields) + "}"


_RUNNER = "the valve runner"


def _split_side(side: SideConfig, name: str):
    """``(block object, {valve name: object})`` of one side, refusing other objects."""
    blocks, valves = [], {}
    for i, o in enumerate(side.objects):
        what = f"{name}.objects[{i}]"
        if o.model.kind == "box" and not o.parent:
            blocks.append((i, o))
        elif o.model.kind == "valve":
            valves[o.name] = (i, o)
        else:
            raise TaskError(
                f"{what}: {_RUNNER} runs a block (a box) with valves on it; {o.name!r} is a "
                f"{o.model.kind} model"
                + (f" on {o.parent!r}" if o.parent else "")
                + " (other objects: not yet)"
            )
    if len(blocks) != 1:
        raise TaskError(
            f"{name}.objects: {_RUNNER} needs exactly one box object without a parent (the "
            f"block the valves stand on); got {len(blocks)}"
        )
    i, block = blocks[0]
    what = f"{name}.objects[{i}]"
    if block.kind not in ("welded", "servoed"):
        raise TaskError(f"{what}.kind: the block is welded or servoed in {_RUNNER}; got free")
    for f in ("mass_kg", "colour"):
        if getattr(block.model, f) is not None:
            raise TaskError(f"{what}.model.{f}: {_RUNNER} takes no {f} for the block")
    for j, v in valves.values():
        if v.parent != block.name:
            raise TaskError(
                f"{name}.objects[{j}].parent: {_RUNNER} mounts every valve on the block "
                f"{block.name!r}; got {v.parent!r}"
            )
        if v.kind != "welded":
            raise TaskError(
                f"{name}.objects[{j}].kind: a valve is welded to its block; got {v.kind!r}"
            )
    if side.frames:
        raise TaskError(
            f"{name}.frames[0]: {_RUNNER} fits the mapping on the valves' grasp frames "
            "(VALVE.grasp) only; other frames: not yet"
        )
    return block, {k: o for k, (_, o) in valves.items()}


def scene_from_task(task: TaskConfig) -> ValveSceneConfig:
    """The valve scene a task describes (checked by the caller with ``check_scene``).

    Args:
        task: a task checked by :func:`~drake_teleop.tasks.schema.checks.check_task`.

    Raises:
        TaskError: one line naming the field the valve runner cannot run.
    """
    blocks, valves = {}, {}
    for side in EVENT_SIDES:
        blocks[side], valves[side] = _split_side(getattr(task, side), side)
    for side, other in (("local", "remote"), ("remote", "local")):
        only = [v for v in valves[side] if v not in valves[other]]
        if only:
            raise TaskError(
                f"{side}.objects: the valves {only} have no namesake on the {other} side; "
                f"{_RUNNER} pairs the two sides' valves by name"
            )
    # The order the plan turns the valves in is the scene's valve order.
    order, turn_deg, pregrasp, vias = [], None, None, []
    for k, s in enumerate(task.plan):
        if s.step == "turn":
            if s.object in order:
                raise TaskError(f"plan[{k}].object: {_RUNNER} turns each valve once")
            order.append(s.object)
            if turn_deg is None:
                turn_deg = s.degrees
            elif s.degrees != turn_deg:
                raise TaskError(
                    f"plan[{k}].degrees: {_RUNNER} turns every valve by one angle "
                    f"({turn_deg}); got {s.degrees}"
                )
        elif s.step == "reach" and pregrasp is None:
            off = [0.0, 0.0, 0.0] if s.offset is None else s.offset
            if off[0] != 0 or off[1] != 0 or not off[2] < 0:
                raise TaskError(
                    f"plan[{k}].offset: {_RUNNER} starts each valve at a pre-grasp backed off "
                    f"along the grasp frame's approach axis ([0, 0, -d]); got {s.offset}"
                )
            pregrasp = -float(off[2])
        elif s.step == "via":
            if not order:
                raise TaskError(
                    f"plan[{k}]: {_RUNNER} passes via-points after a valve's retreat; this "
                    "one comes before the first valve"
                )
            vias.append(
                ViaPointConfig(
                    local=list(s.local), remote=list(s.remote), after_valve=len(order) - 1
                )
            )
        elif s.step not in ("reach", "grasp", "release"):
            raise TaskError(f"plan[{k}].step: {_RUNNER} has no {s.step} step (not yet)")
    if not order or pregrasp is None:
        raise TaskError(
            f"plan: {_RUNNER} needs, per valve, reach (pre-grasp), reach, grasp, turn, "
            "release, reach (retreat); this plan turns no valve or reaches no pre-grasp"
        )
    missing = [v for v in valves["local"] if v not in order]
    if missing:
        raise TaskError(f"plan: {_RUNNER} turns every valve; the plan leaves {missing} unturned")
    expected = []
    for i, name in enumerate(order):
        expected += _valve_plan(name, pregrasp, turn_deg)
        for v in vias:
            if v.after_valve == i:
                expected.append(StepConfig(step="via", local=v.local, remote=v.remote))
    for k, (want, got) in enumerate(zip(expected, task.plan, strict=False)):
        if want != got:
            raise TaskError(
                f"plan[{k}]: {_RUNNER} runs, per valve, reach (pre-grasp), reach, grasp, "
                f"turn, release, reach (retreat), then via steps; expected "
                f"{_step_text(want)} here, got {_step_text(got)}"
            )
    if len(task.plan) != len(expected):
        raise TaskError(
            f"plan: {_RUNNER} expects {len(expected)} steps for {len(order)} valves; got "
            f"{len(task.plan)}"
        )
    want_success = {
        (v, "remote"): SuccessConfig(check="turned", object=v, at_least_deg=SUCCESS_ANGLE_DEG)
        for v in order
    }
    got_success = {}
    for k, s in enumerate(task.success):
        if s.check != "turned" or s.side != "remote" or s.at_least_deg != SUCCESS_ANGLE_DEG:
            raise TaskError(
                f"success[{k}]: {_RUNNER} counts a trial a success when every remote valve "
                f"turned at least {SUCCESS_ANGLE_DEG:g} degrees: {{check: turned, object: "
                f"VALVE, at_least_deg: {SUCCESS_ANGLE_DEG:g}}} per valve; other "
                "predicates: not yet"
            )
        got_success[s.object, s.side] = s
    if got_success.keys() != want_success.keys():
        lacking = sorted(v for v, _ in want_success.keys() - got_success.keys())
        raise TaskError(
            f"success: {_RUNNER} counts every remote valve; a turned check is missing for {lacking}"
        )
    events = []
    for k, e in enumerate(task.events):
        if e.object != blocks[e.side].name:
            raise TaskError(f"events[{k}].object: {_RUNNER} moves only the block")
        if e.move.xyz[2] != 0 or e.move.rpy_deg[0] != 0 or e.move.rpy_deg[1] != 0:
            raise TaskError(
                f"events[{k}].move: {_RUNNER} moves a block in its horizontal plane only "
                "(z = 0, roll = pitch = 0)"
            )
        events.append(
            SceneEventConfig(
                time_s=e.time_s, side=e.side, duration_s=e.duration_s, block=_pose(e.move)
            )
        )
    sides = {}
    for side in EVENT_SIDES:
        block = blocks[side]
        sides[side] = ValveSideConfig(
            base=_pose(getattr(task, side).base),
            block=_pose(block.pose),
            block_size=[float(x) for x in block.model.size],
            valves=[
                ValvePoseConfig(
                    xyz=[float(x) for x in valves[side][v].pose.xyz],
                    rpy_deg=[float(x) for x in valves[side][v].pose.rpy_deg],
                    handle_deg=float(valves[side][v].model.handle_deg or 0.0),
                )
                for v in order
            ],
        )
    extra = task.valve or ValveTaskConfig()
    return ValveSceneConfig(
        name=task.name,
        local=sides["local"],
        remote=sides["remote"],
        turn_deg=float(turn_deg),
        pregrasp_distance=float(pregrasp),
        valve=extra.params,
        via_points=vias,
        fit_points=extra.fit_points,
        events=events,
    )
