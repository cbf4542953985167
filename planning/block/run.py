"""``run_block``: lay the block out, run its stops on an engine, write the journal and report."""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

from planning.block.engine import Engine, default_workers
from planning.block.figures import block_figures
from planning.block.journal import Journal
from planning.block.layout import block_tasks, plan_rows
from planning.block.spec import BlockSpec
from planning.block.task import Fault


def run_block(
    spec: BlockSpec,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    execute_every: int = 0,
    resume: bool = False,
    progress: bool = False,
    plots: bool = True,
    faults: dict[str, Fault] | None = None,
) -> dict:
    """Simulate harvesting the block; the report document (also written into ``out``).

    Args:
        spec: the block.
        out: output folder: ``stops.jsonl`` (the journal), ``block.json``, ``report.md``,
            ``report.html``, ``misses.png``.
        workers: local workers (default one per core); 1 runs in this process without Dask.
        scheduler: address of an existing Dask scheduler (``tcp://HOST:8786``).
        execute_every: run every N-th stop's plan on the simulated arm (0: none).
        resume: keep the stops finished in ``out``'s journal (same block), plan the others.
        progress: a progress bar over the stops on stderr. plots: write ``misses.png``.
        faults: stop key -> injected fault (tests).

    Raises:
        InvalidInput: a bad count, a journal of another block, a scheduler that does not
            answer.
    """
    from arm.errors import InvalidInput
    from arm.model import load_arm
    from planning.block.report import write_report

    if isinstance(execute_every, bool) or not isinstance(execute_every, int) or execute_every < 0:
        raise InvalidInput("--execute-every", execute_every, "an integer >= 0 (0: no execution)")
    out = Path(out)
    t0 = time.perf_counter()
    # a scheduler that does not answer is found first, before the heavy imports
    with Engine(workers or default_workers(), scheduler) as engine:
        load_arm(spec.arm)
        rows = plan_rows(spec)
        tasks = block_tasks(spec, rows, execute_every=execute_every)
        out.mkdir(parents=True, exist_ok=True)
        journal = Journal(
            out / "stops.jsonl",
            digest=f"{spec.digest()}-e{execute_every}",
            stops=len(tasks),
            resume=resume,
        )
        try:
            run = engine.run(tasks, journal, progress=progress, faults=faults)
        finally:
            journal.close()
    doc = {
        "block": asdict(spec),
        "execute_every": execute_every,
        "engine": {
            "engine": run.engine,
            "workers": run.workers,
            "wall_s": time.perf_counter() - t0,
            "stops_wall_s": run.wall_s,
            "startup_s": run.startup_s,
            "resumed_stops": run.resumed,
            "retried": run.retried,
        },
        "figures": block_figures(spec, rows, run.records),
        "stops": run.records,
    }
    doc["files"] = write_report(doc, out, plot=plots)
    return doc
