"""The wheel carries the code and our Drake package, and works without the source tree."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

#: Building the wheel and installing it into a fresh environment take half a minute.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # A copy of the tracked tree, so building leaves no build/ or egg-info in the checkout.
    src = tmp_path_factory.mktemp("src")
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            (src / rel).write_bytes((ROOT / rel).read_bytes())
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation"]
        + ["-w", str(out), str(src)],
        check=True,
        capture_output=True,
    )
    (whl,) = out.glob("drake_teleop-*.whl")
    return whl


def _tree_files(folder: Path, suffixes: set[str]) -> set[str]:
    return {
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if p.is_file() and p.suffix in suffixes and "__pycache__" not in p.parts
    }


def test_wheel_holds_package_xml_every_model_file_and_every_module(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "drake_teleop_models/package.xml" in names
    models = _tree_files(ROOT / "models", {".urdf", ".sdf", ".xml", ".obj", ".mtl", ".png"})
    assert models, "no model files found in models/"
    missing = sorted(m for m in models if f"drake_teleop_models/{m}" not in names)
    assert not missing, f"model files not in the wheel: {missing}"
    code = _tree_files(ROOT / "drake_teleop", {".py", ".yaml"})
    missing = sorted(c for c in code if f"drake_teleop/{c}" not in names)
    assert not missing, f"package files not in the wheel: {missing}"


_CHECK = r"""
import json, sys
import drake_teleop, drake_teleop_models
from drake_teleop.common import models
from drake_teleop.robots import panda, robot_functions
from drake_teleop.cli.main import main
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

plant = MultibodyPlant(0.001)
parser = Parser(plant)
models.add_model_package(parser)
for url in (panda.PANDA_ARM_URL, robot_functions.PANDA_HAND_URL):
    parser.AddModels(url=url)
rc = main(["bilateral", "--duration", "0.2", "--no-plots", "--out", sys.argv[1]])
print(json.dumps({
    "package": drake_teleop.__file__,
    "models": str(models.models_dir()),
    "bodies": plant.num_bodies(),
    "rc": rc,
}))
"""


def test_installed_wheel_works_without_the_source_tree(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target)]
        + [str(wheel)],
        check=True,
        capture_output=True,
    )
    # The wheel's folder comes first on sys.path (an editable install's finder only answers
    # what the path did not), and the working directory is outside the checkout.
    env = {**os.environ, "PYTHONPATH": str(target), "MPLBACKEND": "Agg"}
    run = subprocess.run(
        [sys.executable, "-c", _CHECK, str(tmp_path / "out")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["package"].startswith(str(target)), report
    assert report["models"].startswith(str(target)), report
    assert not report["models"].startswith(str(ROOT)), report
    assert report["bodies"] > 10 and report["rc"] == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["simulated_s"] == pytest.approx(0.2)
