"""Orchard-block harvest simulation: rows of trees, platform stops as independent tasks run
in-process or on Dask distributed, a journal to resume from, and the block report."""

from planning.block.engine import Engine, EngineRun
from planning.block.figures import block_figures, fruit_outcomes
from planning.block.layout import Row, StopTask, block_tasks, plan_rows
from planning.block.run import run_block
from planning.block.spec import BlockSpec, block_from_dict, load_block
from planning.block.task import Fault, plan_stop, warm_up

__all__ = [
    "BlockSpec",
    "Engine",
    "EngineRun",
    "Fault",
    "Row",
    "StopTask",
    "block_figures",
    "block_from_dict",
    "block_tasks",
    "fruit_outcomes",
    "load_block",
    "plan_rows",
    "plan_stop",
    "run_block",
    "warm_up",
]
