"""The worker plugin that warms every Dask worker of a block before it takes a stop."""

from __future__ import annotations

import asyncio

from distributed import Worker
from distributed.diagnostics.plugin import WorkerPlugin

from planning.block.task import warm_up


class WarmUp(WorkerPlugin):
    """:func:`planning.block.task.warm_up` when a worker starts, before it handles a task.

    The scheduler installs the plugin on every worker that joins, so a worker restarted after
    a death (or joining late) is warmed too. The warm-up runs off the worker's event loop, so
    the worker keeps answering the scheduler meanwhile.
    """

    name = "harvest-arm-warm-up"

    async def setup(self, worker: Worker) -> None:
        await asyncio.get_running_loop().run_in_executor(None, warm_up)
