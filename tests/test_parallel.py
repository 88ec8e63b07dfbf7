"""`make test` runs pytest in parallel (issue 27, item 8; tests/README.md "Tests in parallel"):
its workers never build, so every test that needs a build names a target of TEST_DEPS through
conftest's locked make(), and the pytest line has the workers and the 15 slowest tests."""

from __future__ import annotations

import ast
import os
import re
import subprocess
from pathlib import Path

from conftest import ROOT, table

# make's targets that build nothing (they print, or run what the test tests)
QUERIES = {"help", "runtime-flags", "gen-inputs", "_print_var"}
QUERY_FLAGS = {"-n", "-q", "-p", "--dry-run", "--just-print", "--question", "--print-data-base"}
# (file, function) -> why it may run make itself
EXCEPTIONS = {
    ("test_can_hil.py", "hil"): "hil-can boots the qemu guest, what the test tests; make('qemu-can') built it first",
    ("test_codegen.py", "test_make_remakes_the_table_when_any_input_is_newer_also_outside_tasks"):
        "tests the table rule itself, on a gen/ folder of its own (ext_inputs_<pid>): no other make builds it, "
        "and a Spin run under the lock would hold up every worker's make()",
}
MAKE_ARGS = {"-s", "--no-print-directory"}
# make's own view, not the one of a `make test TEST_WORKERS=3` this may run under (MAKEFLAGS)
ENV = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "TEST_WORKERS", "TEST_DEPS")}


def _make_calls(tree: ast.Module) -> list[tuple[str, int, list[str | None]]]:
    """(enclosing function, line, arguments: a string, or None where not a constant) of every
    subprocess call whose argument list starts with "make"."""
    out: list[tuple[str, int, list[str | None]]] = []

    def visit(node: ast.AST, fn: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else fn
            if (isinstance(child, ast.Call) and child.args and isinstance(child.args[0], ast.List)
                    and child.args[0].elts and isinstance(child.args[0].elts[0], ast.Constant)
                    and child.args[0].elts[0].value == "make"):
                args: list[str | None] = []
                for e in child.args[0].elts[1:]:
                    if isinstance(e, ast.Constant) and isinstance(e.value, str):
                        args.append(e.value)
                    elif isinstance(e, ast.Starred):
                        continue   # *target(): TARGET=<t> (runtime_support.target), a variable
                    elif isinstance(e, ast.JoinedStr) and e.values and isinstance(e.values[0], ast.Constant) \
                            and "=" in str(e.values[0].value):
                        args.append(str(e.values[0].value))   # f"VAR={...}": a variable
                    else:
                        args.append(None)
                out.append((name, child.lineno, args))
            visit(child, name)
    visit(tree, "<module>")
    return out


def test_no_test_builds_outside_the_locked_make() -> None:
    """Two workers building the same file at once race on it, and the phony `make gen` proves and
    rewrites gen/<task>/ while other workers read it: a test brings a target up to date with
    conftest's make(), under its lock, and make test has built it before (TEST_DEPS)."""
    bad = []
    for path in sorted((ROOT / "tests").glob("*.py")):
        if path.name == "conftest.py":
            continue
        for fn, line, args in _make_calls(ast.parse(path.read_text(encoding="utf-8"))):
            if any(a in QUERY_FLAGS for a in args if a is not None):
                continue
            files = {i + 1 for i, a in enumerate(args) if a in ("-f", "-C")}   # -f FILE, -C DIR
            targets = [a for i, a in enumerate(args)
                       if i not in files and (a is None or not (a in MAKE_ARGS or a in ("-f", "-C") or "=" in a))]
            if all(t in QUERIES for t in targets) or (path.name, fn) in EXCEPTIONS:
                continue
            bad.append(f"tests/{path.name}:{line} ({fn}): make {' '.join(a or '<expr>' for a in args)}")
    assert not bad, "tests that build outside conftest.make():\n" + "\n".join(bad)


def _make_var(name: str) -> list[str]:
    """The value of a variable of the Makefile (with every rules.mk), as make sees it."""
    r = subprocess.run(["make", "-s", "--no-print-directory", "-f", "Makefile", "-f", "-", "_print_var"],
                       input=f"_print_var:\n\t@echo $({name})\n", cwd=ROOT, capture_output=True, text=True,
                       timeout=120, env=ENV)
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def test_test_deps_hold_what_the_tests_build() -> None:
    """Every shipped task's table and executor, the counting executor, the simulator, the CAN
    tools and guest and the fuzz harnesses are built before pytest starts."""
    deps = set(_make_var("TEST_DEPS"))
    tasks = sorted(p.parent.name for p in (ROOT / "tasks").glob("*/task.yaml"))
    assert tasks, "no task packages under tasks/"
    want = {table(t) for t in tasks} | {f"build/{t}/vf-exec" for t in tasks}
    want |= {"build/red_blocks/vf-exec-count", "build/sim/vf-sim", "build/_test/msgs.a", "can-host", "qemu-can",
             "fuzz-build"}
    assert want <= deps, f"not in TEST_DEPS: {sorted(want - deps)}"


def test_make_test_runs_pytest_with_workers_and_prints_the_slowest() -> None:
    """`make -n` prints the recipe without running it (TEST_DEPS= leaves out the builds)."""
    for workers, flag in (("", "-n auto"), ("TEST_WORKERS=3", "-n 3")):
        r = subprocess.run(["make", "-n", "--no-print-directory", "test", "TEST_DEPS=", *([workers] if workers else [])],
                           cwd=ROOT, capture_output=True, text=True, timeout=120, env=ENV)
        assert r.returncode == 0, r.stderr
        [line] = [ln for ln in r.stdout.splitlines() if re.search(r"-m pytest .* tests$", ln)]
        assert f" {flag} --dist loadgroup " in line and " --durations=15 " in line, line


def test_the_table_target_is_the_file_gen_writes() -> None:
    """table(name) is runtime/rules.mk's rule for gen/<name>/, the file make gen writes."""
    r = subprocess.run(["make", "-n", "--no-print-directory", "-W", "tasks/cross_road/task.yaml", table("cross_road")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120, env=ENV)
    assert r.returncode == 0, r.stderr
    assert "verifsa gen tasks/cross_road" in r.stdout, r.stdout
    assert Path(ROOT / table("cross_road")).name == "vf_table.c"
