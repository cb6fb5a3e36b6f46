"""The one base class of every "your input is wrong" error, and the commands' exit codes.

Kept free of heavy imports: :mod:`drake_teleop.cli.main` catches :class:`InputError` (and its
subclasses: ``SceneError``, ``MappingInputError``, ``MappingFileError``, ``ManifestError``,
``ConfigError``...) and prints its message as one line, exit status 2, without a traceback.
"""

__all__ = [
    "EXIT_FAILED_TRIALS",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_STATUS_HELP",
    "EXIT_USAGE",
    "ConfigError",
    "InputError",
]

EXIT_OK = 0
#: Bad input (an option, a file, a config field): nothing long ran.
EXIT_USAGE = 2
#: Some trial raised; the others ran and summary.json says which and why.
EXIT_FAILED_TRIALS = 3
#: Stopped by SIGINT/SIGTERM; the folder holds what was finished (128 + SIGINT).
EXIT_INTERRUPTED = 130

#: The exit-status paragraph of the commands' ``--help``.
EXIT_STATUS_HELP = (
    "exit status: 0 everything ran; 2 bad input (one line names the option, file or "
    "field; nothing long ran); 3 some trial failed (the others ran; summary.json says which "
    "and why); 130 interrupted by Ctrl-C or SIGTERM (the folder holds what was finished, "
    'summary.json says "complete": false; a second Ctrl-C exits at once)'
)


class InputError(ValueError):
    """Something the user gave (an option, a file, a field of a config) is malformed."""


class ConfigError(InputError):
    """A YAML config file (bilateral config, robot config) is malformed."""
