"""An interactive session recorded as one episode of a LeRobot dataset.

The session's bilateral diagram carries the recording's extension (the same recorder and
cameras as a ``valve`` trial's, :mod:`drake_teleop.recording`); the browser operator sits
outside that diagram, so its wrench and hand target reach the recorder through the
diagram's ``recorder_operator_wrench`` and ``recorder_operator_hand_target`` inputs. The
features are a ``valve`` recording's for the same scene, robots and cameras, so both kinds
of episode can share a dataset. The episode's metadata comes from the session's summary.
"""

from __future__ import annotations

import dataclasses

from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.recording.session import Recording
from drake_teleop.robots import load_robot
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve.episodes.record import check_recording, make_recording, task_text
from drake_teleop.tasks.valve.experiment_config import ValveExperimentConfig
from drake_teleop.tasks.valve.metrics import SUCCESS_ANGLE_DEG

__all__ = [
    "OPERATOR_SIGNALS",
    "check_session_recording",
    "make_session_recording",
    "session_metadata",
    "session_robots",
    "session_task",
]

#: The operator's signals the recorder reads from outside the bilateral diagram, and
#: their sizes: ``{signal name: size}`` (the diagram's inputs ``recorder_<name>``).
OPERATOR_SIGNALS = {"operator_wrench": 6, "operator_hand_target": 7}


def session_robots() -> dict:
    """The session's robots (both sides the defaults of a ``valve`` run: the Panda)."""
    names = ValveExperimentConfig().robots
    return {side: load_robot(getattr(names, side)) for side in ("local", "remote")}


def _experiment(record: RecordConfig) -> ValveExperimentConfig:
    config = ValveExperimentConfig()
    config.record = record
    return config


def check_session_recording(record: RecordConfig, scene, out=None) -> None:
    """Refuses in one line (:class:`~drake_teleop.recording.dataset.DatasetError`) and
    before anything is fitted a recording that cannot be made: no lerobot, a target that
    is neither new, empty nor a dataset, a dataset of other features or rate.

    Args:
        out: the session's folder when known (its ``dataset/`` is the target without
            ``record.to``).
    """
    check_recording(_experiment(record), scene, session_robots(), out)


def make_session_recording(record: RecordConfig, scene, out) -> Recording | None:
    """The session's recording into ``record.to`` or ``<out>/dataset`` (``None`` when
    ``record`` is not active)."""
    return make_recording(_experiment(record), out, session_robots(), scene)


def session_task(method: str, scene) -> str:
    """The episode's task: the scene's valves, by the ``valve`` runs' wording."""
    return task_text(method, len(scene.remote.valves))


def session_metadata(session, summary: dict, record: RecordConfig) -> dict:
    """The episode's line of ``meta/drake_teleop_episodes.jsonl``: method, mapping,
    robots, success (every remote valve of the scene turned at least
    :data:`SUCCESS_ANGLE_DEG`), how the session ended and its summary as the metrics."""
    remote = summary["valve_angles"].get("remote", {})
    finals = [v["final_deg"] for v in remote.values()]
    fit = {"iterative": valve_fits.ITERATIVE_SETTINGS, "nn": valve_fits.NN_SETTINGS}
    config = session.teleop.config
    metrics = {k: v for k, v in summary.items() if k not in ("scene", "machine")}
    return {
        "source": "interactive",
        "method": session.method,
        "mapping": {
            "kind": session.method,
            "fit_settings": dict(fit[session.method]) if session.method in fit else None,
            "fit": summary.get("fit"),
        },
        "robots": {side: getattr(config, side).robot.name for side in ("local", "remote")},
        "scene": session.scene.name,
        "seed": None,
        "success": bool(finals) and all(a >= SUCCESS_ANGLE_DEG for a in finals),
        "complete": bool(summary["complete"]),
        "stop_reason": summary["stop_reason"],
        "channel": dataclasses.asdict(config.channel),
        "feedback": dataclasses.asdict(config.feedback),
        "operator": "meshcat (a person at the browser page)",
        "record": dataclasses.asdict(record),
        "metrics": metrics,
    }
