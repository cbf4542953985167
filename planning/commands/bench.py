"""``harvest-arm bench TOPIC``: benchmarks that print a table and write JSON.

Each topic module in :data:`BENCH_MODULES` exposes ``register_bench(bench_subparsers)``.
"""

from __future__ import annotations

import argparse
import importlib

BENCH_MODULES: list[str] = [
    "planning.commands.pick",
    "planning.commands.bench_handeye",
    "planning.commands.bench_workspace",
    "planning.commands.bench_trajectory",
    "planning.commands.execute",
    "planning.commands.bench_kinematics",
    "planning.commands.mbm",
    "planning.commands.bench_view",
    "planning.commands.bench_block",
]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench`` and every topic's benchmark under it."""
    parser = subparsers.add_parser(
        "bench",
        help="run a benchmark (pinned to one core, repeated, medians)",
        description="Benchmarks print a table and write JSON. They pin themselves to one core.",
    )
    topics = parser.add_subparsers(dest="topic", metavar="TOPIC")
    parser.set_defaults(run=lambda args: (parser.print_help(), 2)[1])
    for name in BENCH_MODULES:
        importlib.import_module(name).register_bench(topics)
