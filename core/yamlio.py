"""YAML loading that remembers line numbers, so that errors can quote the offending line."""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

import yaml

from .errors import VerifsaError, clip, read_text
from .keys import ANY, Schema


class LineDict(dict[str, Any]):
    """A mapping from a YAML file that knows the line of each key (1-based)."""

    lines: dict[str, int]
    line: int


class LineList(list[Any]):
    """A sequence from a YAML file that knows the line of each item (1-based)."""

    lines: list[int]
    line: int


class _Loader(yaml.SafeLoader):
    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        # PyYAML's scalar constructors raise ValueError/IndexError on some tagged or date-like
        # scalars (`!!int abc`, `!!float` with no value, `2001-02-30`): a YAML error at the node
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, IndexError, TypeError) as e:
            what = repr(node.value)[:120] if isinstance(node, yaml.ScalarNode) else node.tag
            raise yaml.constructor.ConstructorError(None, None, f"cannot read {what} ({e})", node.start_mark) from None


def _mapping(loader: _Loader, node: yaml.MappingNode) -> LineDict:
    loader.flatten_mapping(node)
    out = LineDict()
    out.lines = {}
    out.line = node.start_mark.line + 1
    for knode, vnode in node.value:
        if isinstance(knode, yaml.ScalarNode) and knode.tag == "tag:yaml.org,2002:bool":
            # YAML 1.1 reads the keys true/false/on/off/yes/no as booleans ({true: 0.8}
            # would lose its key); a mapping key is kept as the word that was written
            key: Any = knode.value
        else:
            key = loader.construct_object(knode, deep=True)
        try:
            hash(key)
        except TypeError:  # a list or mapping as a key: `? [1, 2]` or `{[1]: 2}`
            raise yaml.constructor.ConstructorError(None, None, f"a key must be a scalar, got {key!r:.120}",
                                                    knode.start_mark) from None
        out[key] = loader.construct_object(vnode, deep=True)
        out.lines[key] = knode.start_mark.line + 1
    return out


def _sequence(loader: _Loader, node: yaml.SequenceNode) -> LineList:
    out = LineList(loader.construct_object(v, deep=True) for v in node.value)
    out.lines = [v.start_mark.line + 1 for v in node.value]
    out.line = node.start_mark.line + 1
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _sequence)


class SourceFile:
    """A loaded YAML file and its text, for error messages of the form
    `path:line: what is wrong` followed by the line itself."""

    def __init__(self, path: Path, error: type[VerifsaError]) -> None:
        self.path = path
        self.error = error
        self.text = read_text(path, error)
        try:
            self.data: Any = yaml.load(self.text, Loader=_Loader)  # noqa: S506 (safe loader)
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
            raise error(f"{where}: not valid YAML: {getattr(e, 'problem', e)}") from None
        except RecursionError:
            raise error(f"{path}: not valid YAML: nested too deeply") from None

    def fail(self, line: int | None, why: str) -> VerifsaError:
        if line is None:
            return self.error(f"{self.path}: {why}")
        lines = self.text.splitlines()
        quoted = clip(lines[line - 1].strip()) if 0 < line <= len(lines) else ""
        return self.error(f"{self.path}:{line}: {why}\n    {line} | {quoted}")


def line_of(container: Any, key: Any) -> int | None:
    """The line of container[key] in its file, or of container itself, when known."""
    if isinstance(container, LineDict):
        return container.lines.get(key, container.line)
    if isinstance(container, LineList) and isinstance(key, int) and 0 <= key < len(container.lines):
        return container.lines[key]
    return getattr(container, "line", None)


def check_keys(src: SourceFile, data: Any, schema: Schema, where: str = "") -> None:
    """Every key of every mapping in data is one the schema (core/keys.py) allows; an unknown
    key is an error with its file:line and the closest known key. Values of the wrong shape
    are left to their readers, which say what they expected."""
    if isinstance(schema, (list, tuple)):
        if isinstance(data, list):
            for i, item in enumerate(data):
                check_keys(src, item, schema[0], f"{where}[{i + 1}]")
        elif isinstance(schema, tuple):
            check_keys(src, data, schema[0], where)
        return
    if schema is None or not isinstance(data, LineDict):
        return
    known = sorted(k for k in schema if k != ANY)
    for key, value in data.items():
        if ANY in schema:
            check_keys(src, value, schema[ANY], f"{where}.{key}" if where else str(key))
            continue
        if key not in schema:
            close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else f" (known: {', '.join(known)})"
            raise src.fail(data.lines.get(key, data.line), f"unknown key {key!r}{' in ' + where if where else ' at the top level'}{hint}")
        check_keys(src, value, schema[key], f"{where}.{key}" if where else str(key))
