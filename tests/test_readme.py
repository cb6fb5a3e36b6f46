"""The README describes commands and options that exist, and CI runs its test command."""

from __future__ import annotations

import argparse
import importlib
import re
from pathlib import Path

from drake_teleop.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _options(command: str) -> set[str]:
    parser = argparse.ArgumentParser()
    importlib.import_module(COMMANDS[command]).add_arguments(parser)
    return {s for a in parser._actions for s in a.option_strings}


def test_every_command_and_option_in_the_readme_exists():
    uses = re.findall(r"drake-teleop (\w+)([^`\n]*)", README)
    assert {c for c, _ in uses} >= {"valve", "toy2d", "bench", "bilateral"}
    for command, rest in uses:
        assert command in COMMANDS, f"README names drake-teleop {command}, which does not exist"
        missing = set(re.findall(r"--[a-z][a-z-]*", rest)) - _options(command)
        assert not missing, f"README: drake-teleop {command} has no options {sorted(missing)}"


def test_ci_runs_the_readme_test_command_word_for_word():
    ci = (ROOT / ".ci" / "run").read_text()
    test_line = next(
        line.strip() for line in README.splitlines() if "pip install" in line and "[test]" in line
    )
    assert test_line in ci
    assert "set -e" in ci  # a failing test fails CI


def test_the_readme_library_names_import_from_where_it_says():
    import drake_teleop.scenarios.bilateral as bilateral
    import drake_teleop.systems as systems

    first = next(line for line in README.splitlines() if line.startswith("from drake_teleop"))
    exec(first, {})  # the README's import line works as written
    drake_side = README[README.index("The Drake side") :]
    drake_side = drake_side[: drake_side.index("\n\n")]
    for name in re.findall(r"`([A-Z][A-Za-z]+)[`(]", drake_side):
        assert hasattr(systems, name) or hasattr(bilateral, name), name
    assert hasattr(bilateral, "logs_to_dict")
