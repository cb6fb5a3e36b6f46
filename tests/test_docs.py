"""The manual builds without a warning, names only what exists, and no text cites an issue."""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The hand-written pages (the API reference is generated, and checked by the build).
PAGES = {
    p.relative_to(ROOT).as_posix(): p.read_text()
    for p in [
        ROOT / "README.md",
        ROOT / "BENCHMARKS.md",
        *sorted(p for p in (ROOT / "docs").rglob("*.md") if "api" not in p.parts),
    ]
}
#: Folders of the repository that a page may name a file in.
_TREES = ("drake_teleop/", "tests/", "scripts/", "studies/", "notebooks/", "models/", "docs/")


def test_the_manual_builds_strictly(tmp_path):
    """``mkdocs build --strict``: a broken link, a missing page, a docstring the API
    reference cannot render or a reference that does not resolve fails the build."""
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "site" / "index.html").is_file()
    assert (tmp_path / "site" / "api" / "mappings" / "index.html").is_file()


def _resolve(dotted: str):
    """The module or attribute a dotted name gives, or ``None``."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError:
            continue
        for name in parts[k:]:
            if not hasattr(obj, name):
                return None
            obj = getattr(obj, name)
        return obj
    return None


def test_names_live_in_the_modules_the_pages_say():
    """Every "`Name` (`drake_teleop.module`" of a page: the module has that name."""
    pairs = [
        (page, name, module)
        for page, text in PAGES.items()
        for name, module in re.findall(r"`([A-Za-z_]\w*)`\s+\(`(drake_teleop(?:\.\w+)+)`", text)
    ]
    assert len(pairs) > 20
    for page, name, module in pairs:
        assert hasattr(importlib.import_module(module), name), f"{page}: {module}.{name}"


def test_dotted_names_and_files_the_pages_name_exist():
    for page, text in PAGES.items():
        for dotted in re.findall(r"`(drake_teleop(?:\.\w+)+)`", text):
            assert _resolve(dotted) is not None, f"{page} names {dotted}, which does not exist"
        for path in re.findall(
            r"`([\w./*-]+\.(?:py|yaml|md|ipynb|png|urdf|sdf|xml))(?:::\w+)?`", text
        ):
            if not path.startswith(_TREES):
                continue
            assert any(ROOT.glob(path)), f"{page} names {path}, which does not exist"


#: "issue" and a number, as a comment citing a tracker item would (built here so that this
#: file does not match it).
_ISSUE = re.compile("issue" + r"s?[\s_#-]*\d+", re.IGNORECASE)


def test_no_text_or_code_cites_an_issue_number():
    files = [ROOT / "README.md", ROOT / "BENCHMARKS.md", ROOT / "mkdocs.yml"]
    for tree, patterns in (
        ("docs", ("*.md",)),
        ("drake_teleop", ("*.py", "*.yaml")),
        ("tests", ("*.py",)),
        ("scripts", ("*.py",)),
        ("studies", ("*.yaml",)),
        ("notebooks", ("*.ipynb",)),
    ):
        for pattern in patterns:
            files += sorted((ROOT / tree).rglob(pattern))
    cited = [
        f"{f.relative_to(ROOT)}:{n}: {line.strip()}"
        for f in files
        for n, line in enumerate(f.read_text().splitlines(), 1)
        if _ISSUE.search(line)
    ]
    assert not cited, "\n".join(cited)
