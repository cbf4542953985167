"""The one text reader (arm/io/read.py): size bound, UTF-8, JSON/YAML errors with line and column,
and a YAML loader that refuses alias bombs. References: the documents are built so the position
of each error, the expansion of each alias and the expected values are known by construction.
"""

from __future__ import annotations

import time

import pytest
import yaml

from arm.errors import FileFormatError
from arm.io.read import load_json, load_yaml, parse_yaml, read_text
from arm.io.sizes import MAX_YAML_ALIAS_NODES, MAX_YAML_ALIASES


def _laughs(levels: int, width: int = 9) -> str:
    """A 'billion laughs' document: level k holds ``width`` aliases of level k-1, so the last
    level expands to width ** levels scalars."""
    lines = [f"l0: &l0 [{', '.join(['lol'] * width)}]"]
    for k in range(1, levels):
        lines.append(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


def test_a_small_alias_document_reads_like_plain_yaml():
    text = "base: &b {x: 1, y: [2, 3]}\ncopy: *b\nmerged: {<<: *b, z: 4}\n"
    assert parse_yaml(text, "s.yaml", "scene") == yaml.safe_load(text)


def test_the_alias_bomb_is_refused_at_once():
    text = _laughs(9)  # 9 ** 9 = 387 M scalars once expanded, from about 300 bytes
    assert len(text.encode()) < 1400
    started = time.process_time()
    with pytest.raises(FileFormatError, match=r"^bomb.yaml: .*aliases expanding to"):
        parse_yaml(text, "bomb.yaml", "scene")
    assert time.process_time() - started < 1.0  # CPU seconds; the expansion would take hours


def test_alias_budgets_are_exact():
    """``x: &x 1`` then N aliases of it: N aliases, each adding one node."""

    def doc(n: int) -> str:
        return "x: &x [1]\ny: [" + ", ".join(["*x"] * n) + "]\n"

    assert len(parse_yaml(doc(MAX_YAML_ALIASES), "s", "scene")["y"]) == MAX_YAML_ALIASES
    with pytest.raises(FileFormatError, match=f"{MAX_YAML_ALIASES + 1} aliases"):
        parse_yaml(doc(MAX_YAML_ALIASES + 1), "s", "scene")
    wide = "a: &a [" + ", ".join(["0"] * 2000) + "]\nb: [" + ", ".join(["*a"] * 6) + "]\n"
    added = 6 * 2001  # six aliases, each one more copy of a 2001-node list
    assert added > MAX_YAML_ALIAS_NODES
    with pytest.raises(FileFormatError, match="aliases expanding"):
        parse_yaml(wide, "s", "scene")


def test_recursive_aliases_and_repeated_keys_are_refused_with_their_place():
    with pytest.raises(FileFormatError, match=r"line 2 column \d+: a recursive alias"):
        parse_yaml("a: 1\nb: &r [1, *r]\n", "s.yaml", "scene")
    with pytest.raises(FileFormatError, match=r"line 3 column 1: the key 'a' given twice"):
        parse_yaml("a: 1\nb: 2\na: 3\n", "s.yaml", "scene")


def test_exponent_floats_read_as_numbers_as_in_json():
    text = "c: [1e-3, 1e300, -2E+2, 1.5e3, 10, '1e3', 1e, e1]\n"
    assert parse_yaml(text, "s", "scene")["c"] == [1e-3, 1e300, -200.0, 1500.0, 10, "1e3",
                                                   "1e", "e1"]  # fmt: skip


def test_syntax_errors_give_line_and_column(tmp_path):
    path = tmp_path / "d.json"
    path.write_text('{\n  "a": [1,\n  2 3]\n}\n')  # the 3 sits at line 3, column 5
    with pytest.raises(FileFormatError, match=r"line 3 column 5: Expecting ',' delimiter"):
        load_json(path, "detections")
    path = tmp_path / "s.yaml"
    path.write_text("a: 1\nb: [1, 2\nc: 3\n")
    with pytest.raises(FileFormatError, match=r"invalid YAML, line 3 column 2"):
        load_yaml(path, "scene")


def test_text_checks(tmp_path):
    path = tmp_path / "x.json"
    path.write_bytes(b'\xef\xbb\xbf{"a": 1}')  # a UTF-8 byte-order mark is fine
    assert load_json(path, "plan") == {"a": 1}
    path.write_bytes(b'{"a":\n "caf\xe9"}')  # Latin-1, on line 2
    with pytest.raises(FileFormatError, match="not UTF-8 on line 2"):
        read_text(path, "plan")
    path.write_bytes(b"a: 1\n\x00")
    with pytest.raises(FileFormatError, match="NUL byte on line 2"):
        read_text(path, "plan")
    path.write_bytes(b" \n\t\n")
    with pytest.raises(FileFormatError, match="an empty file"):
        read_text(path, "plan")
    path.write_bytes(b"x" * 101)
    with pytest.raises(FileFormatError, match="at most"):
        read_text(path, "plan", limit=100)
    assert read_text(path, "plan", limit=101) == "x" * 101
    with pytest.raises(FileFormatError, match="a folder"):
        read_text(tmp_path, "plan")
    with pytest.raises(FileFormatError, match="device or pipe"):
        read_text("/dev/zero", "plan")
