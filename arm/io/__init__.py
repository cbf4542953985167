"""File input and output shared by every reader and writer of harvest-arm.

- :mod:`arm.io.read`: the one reader of text input (size bound, UTF-8, JSON / YAML with the
  line and column of a syntax error, a YAML loader that refuses alias bombs).
- :mod:`arm.io.write`: output paths checked before any work, and files written whole or not at
  all (a temporary file in the same folder, renamed over the target).
- :mod:`arm.io.sizes`: the upper bound of every size a user can ask for.
"""

from arm.io.read import load_json, load_yaml, parse_yaml, read_bytes, read_text
from arm.io.write import (
    atomic_open,
    check_output,
    check_outputs,
    save_figure,
    write_bytes,
    write_text,
)

__all__ = [
    "atomic_open",
    "check_output",
    "check_outputs",
    "load_json",
    "load_yaml",
    "parse_yaml",
    "read_bytes",
    "read_text",
    "save_figure",
    "write_bytes",
    "write_text",
]
