"""The tree shows the architecture: the core (dgvf.core) runs without any network or recording code."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import dgvf.core

CORE = Path(dgvf.core.__file__).parent
RUNTIME_PACKAGES = ("dgvf.runtime", "dgvf.agent", "dgvf.target", "dgvf.monitor", "dgvf.plant")


def core_modules() -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages([str(CORE)], "dgvf.core."))


def test_no_core_module_imports_the_runtime():
    for path in CORE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith((*RUNTIME_PACKAGES, "zenoh", "rerun")), f"{path}: imports {name}"


def test_the_whole_core_imports_without_zenoh_or_rerun():
    code = ("import importlib, sys\n"
            f"for m in {core_modules()!r}:\n"
            "    importlib.import_module(m)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('zenoh', 'rerun'))\n"
            "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
    assert len(core_modules()) > 15


def test_the_images_carry_every_package_the_project_installs():
    """A top-level package missing from the Docker build context breaks every image build."""
    import tomllib

    from dgvf.runtime.containers.images import APP_INPUTS

    root = Path(__file__).resolve().parents[1]
    dirs = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"].values())
    dockerfile = (root / "deploy" / "Dockerfile").read_text()
    allowed = {line[1:] for line in (root / ".dockerignore").read_text().splitlines() if line.startswith("!")}
    for d in sorted(dirs):
        assert f"COPY {d} /src/{d}" in dockerfile, f"deploy/Dockerfile does not copy {d}/"
        assert d in allowed, f".dockerignore leaves {d}/ out of the build context"
        assert d in APP_INPUTS, f"images.APP_INPUTS does not hash {d}/"
