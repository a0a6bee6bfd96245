"""ruff is part of the test command: lint and format are checked with the tests."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO


@pytest.mark.parametrize("args", [["check", "."], ["format", "--check", "."]])
def test_ruff_is_clean(args):
    # The ruff of this interpreter's environment, else the one on PATH.
    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if ruff is None:
        pytest.fail("ruff is not installed: pip install -e '.[test]'")
    result = subprocess.run([ruff, *args], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_readme_python_examples_run():
    """Every ```python block of the README runs as written."""
    import re

    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    assert blocks, "the README has no python example"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})


def test_every_subpackage_is_installed():
    """pyproject's explicit package list names every package under hoil/: a missing one
    installs nowhere but an editable checkout (a non-editable install lost hoil.cli)."""
    import tomllib

    listed = set(
        tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(path.parent.relative_to(REPO).parts)
        for path in (REPO / "hoil").rglob("__init__.py")
    }
    assert found <= listed, sorted(found - listed)


def test_every_data_file_is_installed():
    """Every non-Python file the package reads (presets, zoo cards and actors) matches
    a package-data pattern of pyproject, or a non-editable install would lack it."""
    import tomllib

    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    patterns = [
        f"{package.replace('.', '/')}/{pattern}"
        for package, globs in setuptools["package-data"].items()
        if package.startswith("hoil.") and package != "hoil.observation_splits"
        for pattern in globs
    ]
    files = [
        path.relative_to(REPO)
        for path in (REPO / "hoil").rglob("*")
        if path.is_file()
        and path.suffix not in (".py", ".pyc")
        and "__pycache__" not in path.parts
        and path.name != "py.typed"
    ]
    missing = [str(f) for f in files if not any(f.match(p) for p in patterns)]
    assert not missing, missing
