"""The README and the manual describe commands and options that exist, CI runs the README's
test command, and their code examples run as written."""

from __future__ import annotations

import argparse
import importlib
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from drake_teleop.cli.main import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
#: The manual's pages and the reports, with the README: every text that names a command.
PAGES = {
    p.relative_to(ROOT).as_posix(): p.read_text()
    for p in [ROOT / "README.md", ROOT / "BENCHMARKS.md", *sorted((ROOT / "docs").rglob("*.md"))]
}


def _options(command: str) -> set[str]:
    parser = argparse.ArgumentParser()
    importlib.import_module(COMMANDS[command].module).add_arguments(parser)
    return {s for a in parser._actions for s in a.option_strings}


def test_every_command_and_option_in_the_readme_and_the_manual_exists():
    named = set()
    for page, text in PAGES.items():
        for command, rest in re.findall(r"drake-teleop ([a-z][a-z0-9-]*)([^`\n]*)", text):
            assert command in COMMANDS, f"{page} names drake-teleop {command}, which does not exist"
            missing = set(re.findall(r"--[a-z][a-z-]*", rest)) - _options(command)
            assert not missing, f"{page}: drake-teleop {command} has no options {sorted(missing)}"
            named.add(command)
    assert named == set(COMMANDS), f"no page shows {sorted(set(COMMANDS) - named)}"


def test_the_readme_names_the_main_commands_and_options_that_exist():
    section = README[README.index("## What it does") : README.index("## The library")]
    items = [i for i in re.split(r"\n- ", section)[1:]]
    commands = set()
    for item in items:
        command = re.search(r"drake-teleop ([a-z][a-z0-9-]*)", item).group(1)
        commands.add(command)
        missing = set(re.findall(r"`(--[a-z][a-z-]*)", item)) - _options(command)
        assert not missing, f"README: drake-teleop {command} has no options {sorted(missing)}"
    assert commands >= {"valve", "toy2d", "bilateral", "interactive", "sweep"}


def test_ci_runs_the_readme_test_command_word_for_word():
    ci = (ROOT / ".ci" / "run").read_text()
    for page in ("README.md", "docs/setup.md"):
        test_line = next(
            line.strip()
            for line in PAGES[page].splitlines()
            if "pip install" in line and "[test]" in line
        )
        assert test_line in ci, page


_FAKE_PYTHON = """#!/usr/bin/env bash
# Stands in for python3 and the venv's pip/python: logs each call, fails where told to.
echo "$(basename "$0") $*" >> "$CI_LOG"
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then
    mkdir -p "$3/bin" && cp "$0" "$3/bin/pip" && cp "$0" "$3/bin/python"
fi
case " $* " in *" $CI_FAIL "*) exit 3 ;; esac
exit 0
"""


@pytest.mark.parametrize("fail", ["none", "install", "pytest"])
def test_ci_script_fails_when_the_install_or_a_test_fails(tmp_path, fail):
    """Run .ci/run itself, with python3 / pip / pytest replaced by a logging stand-in (the
    real ones take minutes): it must run the README's steps in order and exit non-zero as
    soon as one of them fails."""
    (tmp_path / ".ci").mkdir()
    shutil.copy(ROOT / ".ci" / "run", tmp_path / ".ci" / "run")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "python3"
    fake.write_text(_FAKE_PYTHON)
    fake.chmod(0o755)
    log = tmp_path / "calls.log"
    env = {
        **os.environ,
        "PATH": f"{bin_dir}:{os.environ['PATH']}",
        "CI_LOG": str(log),
        "CI_FAIL": {"none": "never-matches", "install": "install", "pytest": "pytest"}[fail],
    }
    result = subprocess.run(
        ["bash", str(tmp_path / ".ci" / "run")], env=env, capture_output=True, text=True
    )
    calls = log.read_text().splitlines()
    assert calls[0] == "python3 -m venv .venv"
    assert calls[1] == "pip install -e .[test]"
    if fail == "none":
        assert result.returncode == 0, result.stderr
        assert calls[2:] == ["python -m pytest"]
    else:
        assert result.returncode != 0
        assert calls[-1] == ("pip install -e .[test]" if fail == "install" else "python -m pytest")


def _python_block(text: str, heading: str) -> str:
    section = text[text.index(heading) :]
    return section[section.index("```python") + len("```python") : section.index("```\n\n")]


def test_the_readme_library_example_runs_as_written():
    """The ten lines fit a mapping on three objects moved and turned, and map a hand pose
    and velocity between them there and back."""
    import numpy as np

    scope: dict = {}
    exec(compile(_python_block(README, "## The library in ten lines"), "README.md", "exec"), scope)
    mapping, local, remote = scope["mapping"], scope["local"], scope["remote"]
    assert mapping.fit_report.converged
    p_objects, _ = mapping.forward(local.positions, local.quaternions)
    assert np.abs(p_objects - remote.positions).max() < 2e-3
    # Between the objects the hand moves as they do: about 10 cm along x.
    assert np.allclose(scope["p"], np.add(scope["hand"], [0.1, 0.0, 0.0]), atol=1e-2)
    assert np.allclose(scope["v"], [0.05, 0.0, 0.0], atol=5e-3)
    assert np.allclose(scope["hand_again"], scope["hand"], atol=1e-9)


@pytest.mark.slow
def test_the_manual_own_operator_example_drives_both_robots():
    """The manual's "Your own operator" block, run as written: the user's LeafSystem pushes
    the local hand down and closes the gripper; the remote robot follows through the
    mapping."""
    import numpy as np

    code = _python_block(PAGES["docs/diagram.md"], "## Your own operator")
    scope: dict = {}
    exec(compile(code, "docs/diagram.md", "exec"), scope)
    teleop, simulator = scope["teleop"], scope["simulator"]
    from drake_teleop.teleop.handles import logs_to_dict

    logs = logs_to_dict(teleop, simulator.get_context())
    local_z, remote_z = logs["local_ee_pose"][:, 2], logs["remote_ee_pose"][:, 2]
    # 4 N on the 60 N/m local impedance (0.1 x 600) moves the hand ~6.7 cm down at rest.
    assert local_z[0] - local_z[-1] > 0.03
    # The identity mapping: the remote hand follows to within the tracking lag.
    assert abs(remote_z[-1] - local_z[-1]) < 0.01
    # The command closed both grippers after 1 s (the fingers close on nothing).
    assert logs["local_gripper_width"][0, 0] > 0.07 and logs["local_gripper_width"][-1, 0] < 0.01
    assert logs["remote_gripper_width"][-1, 0] < 0.01
    assert np.isfinite(logs["remote_ee_pose"]).all()
