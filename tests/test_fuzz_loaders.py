"""Property tests (hypothesis) of the loaders of untrusted files: any input gives a result or the
project's own error (core/errors.py, with a message), never another exception.

Inputs: random bytes; random YAML documents; the real task packages' task.yaml / model.yaml with
one subtree replaced by a random YAML value (so that the deep checks are reached, not only the
first one); random JSON lines, JSON values and text for the JSON-lines reader and the transcripts.
"""

from __future__ import annotations

import copy
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifsa.core.errors import GlmError, ModelError, TaskError, VerifsaError
from verifsa.core.jsonl import read_objects
from verifsa.core.task import load_task
from verifsa.core.yamlio import SourceFile
from verifsa.synth.glm.transcript import Transcript
from verifsa.synth.verify.model import load_model

from conftest import ROOT
TASKS = ["red_blocks", "cross_road", "parcel_sort"]
SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
DEEP = settings(SETTINGS, max_examples=300)  # one subtree of a real file replaced: many places to reach

# --- strategies ----------------------------------------------------------------------------

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=30),
    st.sampled_from(["noop", "true", "false", "all", "explicit", "factored", "verifsa.model/1", "replay",
                     "block_red", "place_block", "G !x", "a & (b | !c)", "((((", "", " ", "\x00", "é",
                     "0x10", "1e400", ".inf", "2001-02-30", "~", "<<"]),
)
yaml_values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.one_of(st.text(max_size=12), st.integers(), st.booleans()),
                                            inner, max_size=4)),
    max_leaves=12,
)
json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), st.text(max_size=20)),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=10), inner, max_size=3)),
    max_leaves=8,
)
ODD_VALUES: list[Any] = [float("inf"), float("-inf"), float("nan"), [1], [[1]], {"a": 1}, [{"a": 1}], [], {}, None, True, 0,
              -1, 2**31, 2**64, 1e300, 0.5, "", "x", "s100", "noop"]
KINDS: list[Any] = [float("inf"), float("nan"), [1], {"a": 1}, None]  # one of each kind, for the exhaustive tests
# values that are wrong in a typed place: non-finite numbers, containers where a name is expected
odd_values = st.sampled_from(ODD_VALUES)
# YAML and JSON text that is hard on parsers: odd tags, bad dates and numbers, deep nesting,
# unhashable keys, anchors, huge integers
nasty_yaml = st.sampled_from([
    "a: !!int abc\n", "a: !!float x\n", "a: 2001-02-30\n", "a: !!timestamp 2001-13-01\n", "? [1, 2]\n: x\n",
    "{[1]: 2}\n", "? {a: 1}\n: b\n", "a: &x [*x]\n", "a: !!binary '!!'\n", "a: !!python/object:os.system x\n",
    "[" * 2000 + "]" * 2000 + "\n", "a: " + "{b: " * 500 + "1" + "}" * 500 + "\n", "a: " + "9" * 5000 + "\n",
    "<<: 5\n", "<<: [1]\n", "a: !!set {x, y}\n", "a: !!omap [1]\n", "a: !!pairs [x]\n", "%YAML 9.9\n---\na: 1\n",
    "\ufeffname: x\n", "a: b\0c\n", "--- !!map\n? a\n",
])
nasty_json = st.sampled_from([
    "[" * 100000, "{\"a\":" * 50000 + "1" + "}" * 50000, "1" * 5000, "{\"prompt\": " + "9" * 5000 + "}",
    "NaN", "{\"prompt\": NaN, \"completion\": Infinity}", "\ud800", "{\"prompt\": \"\\ud800\", \"completion\": \"x\"}",
    "{\"prompt\": \"a\", \"completion\": \"b\"}", "{\"prompt\": \"a\", \"completion\": \"c\"}", "\x00", "{}",
])


@pytest.fixture(scope="module")
def scratch() -> Iterator[Path]:
    d = Path(tempfile.mkdtemp(prefix="verifsa-fuzz-"))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def expect_own_error(fn: Callable[[], Any], error: type[VerifsaError]) -> None:
    """fn() returns, or raises `error` (or a subclass) with a message; anything else fails."""
    try:
        fn()
    except error as e:
        assert str(e).strip(), f"{type(e).__name__} without a message"
    # any other exception propagates and fails the test, with hypothesis's minimal example


def real_yaml(task: str, name: str) -> Any:
    return yaml.safe_load((ROOT / "tasks" / task / name).read_text(encoding="utf-8"))


def paths(tree: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a subtree of a YAML tree (the root included)."""
    out = [prefix]
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += paths(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += paths(v, prefix + (i,))
    return out


def replaced(tree: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    out = copy.deepcopy(tree)
    node = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return out


def dump(tree: Any) -> str:
    try:
        return yaml.safe_dump(tree, allow_unicode=True, sort_keys=False)
    except yaml.YAMLError:
        return repr(tree)  # a value safe_dump refuses: its repr is YAML-ish text too


def task_dir(scratch: Path, task: str, text: str | bytes) -> Path:
    """A copy of tasks/<task> whose task.yaml is text (the files it names stay)."""
    d = scratch / f"task-{task}"
    if not d.exists():
        shutil.copytree(ROOT / "tasks" / task, d)
    p = d / "task.yaml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
    return d


def write(scratch: Path, name: str, text: str | bytes) -> Path:
    p = scratch / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
    return p


# --- YAML: the reader, task.yaml, model.yaml -------------------------------------------------

@SETTINGS
@given(data=st.one_of(st.binary(max_size=300), st.text(max_size=300).map(lambda s: s.encode("utf-8")),
                      nasty_yaml.map(lambda s: s.encode("utf-8", "surrogatepass"))))
def test_yaml_reader_any_bytes(scratch: Path, data: bytes) -> None:
    p = write(scratch, "any.yaml", data)
    expect_own_error(lambda: SourceFile(p, TaskError), TaskError)


@SETTINGS
@given(task=st.sampled_from(TASKS), data=st.one_of(st.binary(max_size=300), yaml_values.map(dump), nasty_yaml))
def test_task_yaml_any_document(scratch: Path, task: str, data: str | bytes) -> None:
    d = task_dir(scratch, task, data)
    expect_own_error(lambda: load_task(d), TaskError)


@DEEP
@given(task=st.sampled_from(TASKS), pick=st.integers(min_value=0), value=st.one_of(odd_values, yaml_values, nasty_yaml))
def test_task_yaml_one_subtree_replaced(scratch: Path, task: str, pick: int, value: Any) -> None:
    tree = real_yaml(task, "task.yaml")
    ps = paths(tree)
    text = dump(replaced(tree, ps[pick % len(ps)], value))
    d = task_dir(scratch, task, text)
    expect_own_error(lambda: load_task(d), TaskError)


@pytest.mark.parametrize("task", TASKS)
def test_task_yaml_every_subtree_every_odd_value(scratch: Path, task: str) -> None:
    """Exhaustive where random sampling is thin: each place of the real file, each kind of odd value."""
    tree = real_yaml(task, "task.yaml")
    for path in paths(tree):
        for value in KINDS:
            d = task_dir(scratch, task, dump(replaced(tree, path, value)))
            expect_own_error(lambda: load_task(d), TaskError)


@pytest.mark.parametrize("task", TASKS)
def test_model_yaml_every_subtree_every_odd_value(scratch: Path, task: str) -> None:
    props, actions = task_names(task)
    tree = real_yaml(task, "model.yaml")
    for path in paths(tree):
        for value in KINDS:
            p = write(scratch, "model.yaml", dump(replaced(tree, path, value)))
            expect_own_error(lambda: load_model(p, props, actions), ModelError)


def task_names(task: str) -> tuple[list[str], list[str]]:
    t = load_task(ROOT / "tasks" / task)
    return t.prop_names, t.action_names


@SETTINGS
@given(task=st.sampled_from(TASKS), data=st.one_of(st.binary(max_size=300), yaml_values.map(dump), nasty_yaml))
def test_model_yaml_any_document(scratch: Path, task: str, data: str | bytes) -> None:
    props, actions = task_names(task)
    p = write(scratch, "model.yaml", data)
    expect_own_error(lambda: load_model(p, props, actions), ModelError)


@DEEP
@given(task=st.sampled_from(TASKS), pick=st.integers(min_value=0), value=st.one_of(odd_values, yaml_values, nasty_yaml))
def test_model_yaml_one_subtree_replaced(scratch: Path, task: str, pick: int, value: Any) -> None:
    props, actions = task_names(task)
    tree = real_yaml(task, "model.yaml")
    ps = paths(tree)
    p = write(scratch, "model.yaml", dump(replaced(tree, ps[pick % len(ps)], value)))
    expect_own_error(lambda: load_model(p, props, actions), ModelError)


# --- JSON lines: the reader and the transcripts ----------------------------------------------

json_lines = st.lists(st.one_of(json_values.map(lambda v: json.dumps(v)), st.text(max_size=40), nasty_json,
                                st.fixed_dictionaries({"prompt": json_values, "completion": json_values},
                                                      optional={"model": json_values, "source": json_values})
                                .map(json.dumps)),
                      max_size=6).map("\n".join)


@SETTINGS
@given(data=st.one_of(st.binary(max_size=300), json_lines))
def test_jsonl_reader_any_input(scratch: Path, data: str | bytes) -> None:
    p = write(scratch, "any.jsonl", data)
    expect_own_error(lambda: list(read_objects(p, GlmError)), GlmError)


@SETTINGS
@given(data=st.one_of(st.binary(max_size=300), json_lines))
def test_transcript_any_input(scratch: Path, data: str | bytes) -> None:
    p = write(scratch, "transcript.jsonl", data)
    expect_own_error(lambda: Transcript.load(p), GlmError)


@pytest.mark.parametrize("task", TASKS)
def test_real_files_still_load(task: str) -> None:
    t = load_task(ROOT / "tasks" / task)
    load_model(t.model, t.prop_names, t.action_names)
    assert Transcript.load(t.glm.transcript).by_prompt


# --- bounds the loader enforces (issue 25, item 11) -------------------------------------------

@pytest.mark.parametrize("value", [0, -1, 65536, 2**31, 2**63, 1.5, 20000.5, float("nan"), float("inf")])
def test_timeout_ms_beyond_what_can_carries_is_refused(tmp_path: Path, value: Any) -> None:
    """An action's timeout_ms must fit every transport (1..65535: CAN's 16 bits): above it CAN
    would carry another timeout than the proof's and the executor's; the error names the file,
    the line and the value."""
    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "tasks" / "cross_road", pkg)
    y = pkg / "task.yaml"
    text = y.read_text()
    assert "    timeout_ms: 30000\n" in text
    y.write_text(text.replace("    timeout_ms: 30000\n", f"    timeout_ms: {yaml.safe_dump(value).split(chr(10))[0]}\n", 1))
    with pytest.raises(TaskError) as e:
        load_task(pkg)
    msg = str(e.value)
    assert str(y) in msg and "timeout_ms" in msg and "1..65535" in msg, msg
    assert "timeout_ms:" in msg.splitlines()[-1]    # the line quoted


@pytest.mark.parametrize("value", [1, 65535])
def test_timeout_ms_at_the_bounds_is_accepted(tmp_path: Path, value: int) -> None:
    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "tasks" / "cross_road", pkg)
    y = pkg / "task.yaml"
    y.write_text(y.read_text().replace("    timeout_ms: 30000\n", f"    timeout_ms: {value}\n", 1))
    assert value in [a.timeout_ms for a in load_task(pkg).actions]
