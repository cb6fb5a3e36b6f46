"""The recording options of ``interactive`` and ``sweep`` (``valve`` has its own, laid over
its config file): ``--record``, ``--record-to``, ``--record-rate-hz``, ``--cameras``."""

from __future__ import annotations

import argparse

from drake_teleop.common.errors import InputError
from drake_teleop.recording.recording_config import (
    CAMERA_CHOICES,
    RecordConfig,
    check_record_config,
)

_OPTIONS = {"rate_hz": "--record-rate-hz", "cameras": "--cameras", "to": "--record-to"}


class RecordOptionError(InputError):
    """A recording option that cannot be used (one line, naming it)."""


def add_record_arguments(
    parser: argparse.ArgumentParser, *, what: str, record_to: bool | str
) -> None:
    """Adds the recording options; ``what``: what is recorded as an episode (for the
    help); ``record_to``: ``True`` offers ``--record-to``, a string is why the command
    refuses it (a hidden option, so that the refusal says why)."""
    parser.add_argument(
        "--record",
        action="store_true",
        help=f"record {what} as an episode of a LeRobot dataset (needs the lerobot "
        "extra: pip install -e '.[lerobot]'; see the manual's Recording page)",
    )
    if isinstance(record_to, str):
        parser.add_argument("--record-to", default=None, help=argparse.SUPPRESS)
        parser.set_defaults(record_to_refused=record_to)
    elif record_to:
        parser.add_argument(
            "--record-to",
            metavar="DIR",
            default=None,
            help="record into the LeRobot dataset in DIR instead of dataset/ in --out (a "
            "new or empty folder, or a dataset with the same features and rate: appended "
            "to; implies --record)",
        )
    parser.add_argument(
        "--record-rate-hz",
        type=float,
        default=None,
        help="frames per simulated second of a recording, a whole number (default: 30)",
    )
    parser.add_argument(
        "--cameras",
        choices=list(CAMERA_CHOICES),
        default=None,
        help="a recording's videos: none (default), scene (a scene camera per side) or all "
        "(and a wrist camera on the remote hand), 320 x 240, rendered with Drake's VTK engine",
    )


def record_config_from_args(args: argparse.Namespace) -> RecordConfig:
    """The :class:`RecordConfig` the options ask for.

    Raises:
        RecordOptionError: a bad rate, or ``--record-rate-hz`` / ``--cameras`` without
            ``--record`` (they would silently do nothing).
    """
    to = getattr(args, "record_to", None)
    refused = getattr(args, "record_to_refused", None)
    if to is not None and refused:
        raise RecordOptionError(f"--record-to is not an option of this command: {refused}")
    if to is not None and not str(to).strip():
        raise RecordOptionError("--record-to needs a folder, got an empty name")
    config = RecordConfig(enabled=bool(args.record or to), to=str(to or ""))
    if args.record_rate_hz is not None:
        config.rate_hz = args.record_rate_hz
    if args.cameras is not None:
        config.cameras = args.cameras
    if not config.active:
        for dest, option in (("record_rate_hz", "--record-rate-hz"), ("cameras", "--cameras")):
            if getattr(args, dest) is not None:
                raise RecordOptionError(f"{option} needs --record")
    for name, problem in check_record_config(config):
        raise RecordOptionError(f"{_OPTIONS.get(name, name)} {problem}")
    return config
