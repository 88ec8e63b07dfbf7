"""The room map (README.md, docs/design.md section 1): which Python room may import which.

    core        imports no room
    synth       core
    perception  core                       (runs on the robot: nothing of the offline tool chain)
    deploy      core, synth, perception
    synth/cli.py alone reaches deploy, lazily: `verifsa view` and `verifsa export` are deploy's

Every module is imported as verifsa.<room>.<module>; a top-level `import synth` would load a
second copy of a module (two classes of one error, two registries), so none exists.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT
ROOMS = ("core", "synth", "perception", "deploy")
MAY_IMPORT = {
    "core": set(),
    "synth": {"core"},
    "perception": {"core"},
    "deploy": {"core", "synth", "perception"},
}
# (file, room) pairs allowed beyond MAY_IMPORT, each with its reason
EXCEPTIONS = {("synth/cli.py", "deploy"): "the verifsa command's view and export subcommands are deploy's"}


def _python_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "*.py"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout.split()
    return [ROOT / p for p in out if not p.startswith(("gen/", "build/", "verifsa/")) and (ROOT / p).is_file()]


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in path; relative ones resolved in its package."""
    tree = ast.parse(path.read_text(), str(path))
    rel = path.relative_to(ROOT).with_suffix("")
    package = ["verifsa", *rel.parts[:-1]] if rel.parts[0] in ROOMS else list(rel.parts[:-1])
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names]  # `from verifsa import synth`
    return out


def test_no_module_imports_a_room_by_its_top_level_name() -> None:
    bad = [f"{p.relative_to(ROOT)}:{line}: import {m} (write verifsa.{m})"
           for p in _python_files() for line, m in _imports(p) if m.split(".")[0] in ROOMS]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("room", ROOMS)
def test_a_room_imports_only_the_rooms_below_it(room: str) -> None:
    bad = []
    for p in sorted((ROOT / room).rglob("*.py")):
        rel = p.relative_to(ROOT).as_posix()
        for line, m in _imports(p):
            parts = m.split(".")
            if len(parts) < 2 or parts[0] != "verifsa" or parts[1] not in ROOMS or parts[1] == room:
                continue
            if parts[1] not in MAY_IMPORT[room] and (rel, parts[1]) not in EXCEPTIONS:
                bad.append(f"{rel}:{line}: imports {m}")
    assert not bad, "\n".join(bad)


def test_the_robot_side_loads_nothing_of_the_offline_tool_chain() -> None:
    # perception runs on the robot: it reads task packages and calibration files through core and
    # never pulls in synthesis, model checking, language models or code generation
    code = ("import sys, verifsa.perception.cli, verifsa.perception.node, verifsa.perception.task_io\n"
            "print(' '.join(sorted(m for m in sys.modules if m.startswith(('verifsa.synth', 'verifsa.deploy'))"
            " or m.split('.')[0] in ('synth', 'deploy', 'stormpy', 'openai', 'transformers'))))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == []


def test_the_namespace_links_are_the_rooms() -> None:
    for room in ROOMS:
        link = ROOT / "verifsa" / room
        assert link.is_symlink() and link.resolve() == (ROOT / room).resolve(), link
