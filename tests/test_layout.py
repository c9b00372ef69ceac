"""The tree shows the architecture: the core (dgvf.core) runs without any network or recording code."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import dgvf.core

CORE = Path(dgvf.core.__file__).parent
RUNTIME_PACKAGES = ("dgvf.runtime", "dgvf.agent", "dgvf.target", "dgvf.monitor", "dgvf.plant", "dgvf.recorder")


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


# The layers of docs/architecture.md, from the bottom: each may import only the layers below it
# (and itself). The processes never import one another; only the orchestration (the launcher,
# lock step, the CLI, containers) puts them together.
ROOT = Path(__file__).resolve().parents[1]
PLUMBING = ("dgvf.runtime.admission", "dgvf.runtime.argtypes", "dgvf.runtime.clock", "dgvf.runtime.faults",
            "dgvf.runtime.net", "dgvf.runtime.protocol", "dgvf.runtime.reconfig", "dgvf.runtime.robot_io",
            "dgvf.runtime.ros2", "dgvf.runtime.schedule", "dgvf.runtime.security", "dgvf.runtime.signing",
            "dgvf.runtime.transport")
PROCESSES = ("dgvf.agent", "dgvf.target", "dgvf.plant", "dgvf.monitor", "dgvf.recorder")


def modules() -> dict[str, Path]:
    """Every module of the package by its installed name (agent/ is dgvf.agent, ...)."""
    import tomllib

    dirs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    out = {}
    for package, folder in dirs.items():
        for path in (ROOT / folder).glob("*.py") if package != "dgvf" else (ROOT / "dgvf").rglob("*.py"):
            rel = path.relative_to(ROOT / folder).with_suffix("")
            name = ".".join([package, *rel.parts]).removesuffix(".__init__")
            out[name] = path
    return out


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The modules of dgvf a module imports (absolute or relative, at any depth of the file):
    ``from dgvf.runtime import protocol`` imports dgvf.runtime.protocol, not dgvf.runtime."""
    out = set()
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            for a in node.names:
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base)
    return {m for m in out if m.startswith("dgvf")}


def layer(name: str) -> int:
    if name.startswith("dgvf.core"):
        return 0
    if name.startswith(PLUMBING):
        return 1
    if name.startswith(PROCESSES):
        return 2
    return 3   # dgvf.runtime's orchestration, dgvf.cli, dgvf.progress


def test_every_module_imports_only_the_layers_below_its_own():
    found = modules()
    assert "dgvf.agent.main" in found and "dgvf.runtime.protocol.validate" in found
    bad = []
    for name, path in found.items():
        for other in imports(name, path, found) & found.keys():
            other_process = layer(name) == layer(other) == 2 and other.split(".")[1] != name.split(".")[1]
            if layer(other) > layer(name) or other_process:
                bad.append(f"{name} imports {other}")
    assert bad == []


def test_no_two_modules_import_each_other_even_through_others():
    """No import cycle, at any depth and with the imports inside functions counted too."""
    found = modules()
    graph = {name: imports(name, path, found) & found.keys() - {name} for name, path in found.items()}

    def reached(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in graph[todo.pop()] - seen:
                seen.add(nxt)
                todo.append(nxt)
        return seen

    assert [(a, b) for a in graph for b in graph[a] if a in reached(b)] == []


def test_every_package_of_the_tree_is_installed():
    """A folder with an __init__.py that pyproject.toml does not list is missing from every image."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    packages = {name for name, path in modules().items() if path.name == "__init__.py"}
    assert packages == listed
