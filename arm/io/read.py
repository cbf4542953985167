"""The one reader of text input files: size-bounded, UTF-8, and JSON or YAML parsed with the line
and column of any syntax error.

Every error is a :class:`arm.errors.FileFormatError` whose field is the file path, so the CLI
prints one line such as ``scene.yaml: got 'line 4 column 9: ...', expected a YAML scene``.
"""

from __future__ import annotations

import json
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from arm.errors import FileFormatError
from arm.io.sizes import (
    DEFAULT_FILE_BYTES,
    MAX_FILE_BYTES,
    MAX_YAML_ALIAS_NODES,
    MAX_YAML_ALIASES,
)

_Base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def max_bytes(what: str) -> int:
    """The size bound [bytes] of an input file of kind ``what`` (``sizes.MAX_FILE_BYTES``)."""
    return MAX_FILE_BYTES.get(what, DEFAULT_FILE_BYTES)


def _megabytes(n: int) -> str:
    return f"{n / (1 << 20):g} MiB"


def read_bytes(
    path: str | Path, what: str, *, expected: str | None = None, limit: int | None = None
) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` (default ``max_bytes(what)``).

    Refused (FileFormatError naming the path): a missing or unreadable file, a folder, a device or
    pipe, a file above the limit (checked before reading), an empty file.

    Args:
        path: the file.
        what: its kind (``"scene"``), for the size bound and the messages.
        expected: what an empty file is told it should be (default ``a {what} file``).
        limit: size bound [bytes] instead of the kind's.
    """
    limit = max_bytes(what) if limit is None else limit
    expected = expected or f"a {what} file"
    path = Path(path)
    try:
        info = path.stat()
    except OSError as error:
        reason = error.strerror or "unreadable"
        raise FileFormatError(str(path), reason, f"a readable {what} file") from None
    if stat.S_ISDIR(info.st_mode):
        raise FileFormatError(str(path), "a folder", f"a {what} file")
    if not stat.S_ISREG(info.st_mode):
        raise FileFormatError(str(path), "a device or pipe", f"a regular {what} file")
    if info.st_size > limit:
        size = _megabytes(info.st_size)
        raise FileFormatError(str(path), size, f"a {what} file of at most {_megabytes(limit)}")
    try:
        with path.open("rb") as handle:
            data = handle.read(limit + 1)
    except OSError as error:
        reason = error.strerror or "unreadable"
        raise FileFormatError(str(path), reason, f"a readable {what} file") from None
    if len(data) > limit:  # grew while we looked
        raise FileFormatError(str(path), "a growing file", f"a {what} file of at most {limit} B")
    if not data.strip():
        raise FileFormatError(str(path), "an empty file", expected)
    return data


def read_text(
    path: str | Path, what: str, *, expected: str | None = None, limit: int | None = None
) -> str:
    """The text of ``path`` (UTF-8, an optional byte-order mark dropped); see :func:`read_bytes`.

    Binary data (a NUL byte) and bytes that are not UTF-8 are refused with their line.
    """
    data = read_bytes(path, what, expected=expected, limit=limit)
    nul = data.find(b"\x00")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise FileFormatError(str(path), f"binary data (a NUL byte on line {line})", f"a {what} "
                              "text file (UTF-8)")  # fmt: skip
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise FileFormatError(
            str(path), f"bytes that are not UTF-8 on line {line}", f"a {what} text file (UTF-8)"
        ) from None
    return text.removeprefix("\ufeff")


def load_json(
    path: str | Path, what: str, *, expected: str | None = None, limit: int | None = None
) -> Any:
    """The JSON document in ``path``; a syntax error names its line and column."""
    text = read_text(path, what, expected=expected or f"a {what} JSON", limit=limit)
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        where = f"line {error.lineno} column {error.colno}: {error.msg}"
        raise FileFormatError(str(path), where, "valid JSON") from None
    except RecursionError:
        raise FileFormatError(str(path), "nesting too deep", "valid JSON") from None


class _AliasBudget(Exception):
    def __init__(self, reason: str, mark: Any):
        super().__init__(reason)
        self.reason = reason
        self.mark = mark


class BoundedLoader(_Base):
    """A safe YAML loader that refuses alias bombs and keys given twice.

    At most ``MAX_YAML_ALIASES`` aliases per document, adding at most ``MAX_YAML_ALIAS_NODES``
    nodes once expanded; recursive aliases are refused. Nodes are checked before any object is
    built, so a 1 kB "billion laughs" document costs microseconds.
    """

    def construct_document(self, node: yaml.Node) -> Any:
        _check_aliases(node)
        return super().construct_document(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                key = key_node.value
                if key in seen:
                    raise _AliasBudget(f"the key {key!r} given twice", key_node.start_mark)
                seen[key] = True
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 reads 1e-3 and 1e300 as strings (a float needs a dot and a signed exponent);
# YAML 1.2 and JSON read them as numbers, and so does this loader.
BoundedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _check_aliases(root: yaml.Node) -> None:
    """Expanded sizes bottom-up without recursion; a node reached twice is an alias."""
    size: dict[int, int] = {}
    on_path: set[int] = set()
    edges = 0
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in _children(node))
            continue
        if key in size:
            continue
        on_path.add(key)
        stack.append((node, True))
        for child in reversed(_children(node)):
            edges += 1
            if id(child) in on_path:
                raise _AliasBudget("a recursive alias", child.start_mark)
            stack.append((child, False))
    literal = len(size)
    aliases = edges - (literal - 1)
    if aliases > MAX_YAML_ALIASES:
        raise _AliasBudget(f"{aliases} aliases (at most {MAX_YAML_ALIASES})", root.start_mark)
    expanded = size[id(root)]
    if expanded - literal > MAX_YAML_ALIAS_NODES:
        raise _AliasBudget(
            f"aliases expanding to {expanded:,} nodes ({MAX_YAML_ALIAS_NODES:,} more at most)",
            root.start_mark,
        )


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def parse_yaml(text: str, source: str, what: str, expected: str | None = None) -> Any:
    """The YAML document in ``text``; errors name ``source`` with the line and column."""
    expected = expected or f"a YAML {what}"
    loader = BoundedLoader(text)
    try:
        return loader.get_single_data()
    except _AliasBudget as error:
        where = _where(error.mark)
        raise FileFormatError(source, f"{where}{error.reason}", expected) from None
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        problem = error.problem or error.context or "invalid YAML"
        value = f"invalid YAML, {_where(mark)}{problem}"
        raise FileFormatError(source, value, expected) from None
    except yaml.YAMLError as error:
        detail = " ".join(str(error).split())
        raise FileFormatError(source, f"invalid YAML: {detail}", expected) from None
    except RecursionError:
        raise FileFormatError(source, "invalid YAML: nesting too deep", expected) from None
    finally:
        loader.dispose()


def _where(mark: Any) -> str:
    if mark is None:
        return ""
    return f"line {mark.line + 1} column {mark.column + 1}: "


def load_yaml(
    path: str | Path, what: str, *, expected: str | None = None, limit: int | None = None
) -> Any:
    """The YAML document in ``path`` (:func:`read_text`, then :class:`BoundedLoader`)."""
    expected = expected or f"a YAML {what}"
    text = read_text(path, what, expected=expected, limit=limit)
    return parse_yaml(text, str(path), what, expected)
