"""The block report: ``block.json`` (every figure), ``report.md`` and ``report.html``
(the same tables, the miss map embedded) and ``misses.png``."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from planning.commands._common import to_jsonable


def _f(value, digits: int = 1) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _count_tables(f: dict) -> tuple[tuple, tuple, tuple]:
    """The block's counts: in all, by fruit category, by row (header, rows) each."""
    counts = (
        ["", "fruits", "reachable", "planned", "picked"],
        [["block", f["fruits"], f["reachable"], f["planned"], f["picked"]]],
    )
    by_cat = (
        ["category", "fruits", "reachable", "planned", "picked"],
        [
            [c, v["fruits"], v["reachable"], v["planned"], v["picked"]]
            for c, v in f["by_category"].items()
        ],
    )
    by_row = (
        ["row", "stops", "fruits", "reachable", "planned", "picked"],
        [
            [r, v["stops"], v["fruits"], v["reachable"], v["planned"], v["picked"]]
            for r, v in f["by_row"].items()
        ],
    )
    return counts, by_cat, by_row


def _time_tables(f: dict) -> tuple[tuple, tuple]:
    """Times per planned fruit, and block time and throughput (header, rows) each."""
    times = (
        ["per planned fruit", "arm [s]", "platform [s]", "planning [s]"],
        [
            [
                "",
                _f(f["arm_time_per_fruit_s"], 2),
                _f(f["platform_time_per_fruit_s"], 2),
                _f(f["planning_time_per_fruit_s"], 2),
            ]
        ],
    )
    tp = f["throughput_fruit_per_h"]
    through = (
        ["planning", "block time [h]", "throughput [fruit/h]", "formula"],
        [
            [
                "not overlapped",
                _f(f["block_time_s"]["sequential"] / 3600, 2),
                _f(tp["sequential"], 0),
                f["throughput_formulas"]["sequential"],
            ],
            [
                "overlapped with motion",
                _f(f["block_time_s"]["overlapped"] / 3600, 2),
                _f(tp["overlapped"], 0),
                f["throughput_formulas"]["overlapped"],
            ],
        ],
    )
    return times, through


def _block_items(doc: dict, counts: tuple) -> list:
    """The "Block" section: what was run, the counts, and what was picked."""
    f, e, s = doc["figures"], doc["engine"], doc["block"]
    pct = (lambda n: f" ({100 * n / f['fruits']:.0f}%)") if f["fruits"] else (lambda n: "")
    return [
        f"{s['rows']} rows x {s['trees_per_row']} trees ({s['canopy']}, "
        f"{s['fruits_per_tree']} fruits per tree), arm {s['arm']} on a "
        f"{s['base_height']} m platform at {s['platform_speed']} m/s, seed {s['seed']}; "
        f"{f['stops']} platform stops ({f['stops_done']} planned, "
        f"{len(f['stops_failed'])} failed, {len(f['stops_retried'])} retried), "
        f"{e['workers']} worker(s) ({e['engine']}), wall {e['wall_s']:.0f} s.",
        counts,
        f"Planned{pct(f['planned'])}; picked on the simulated arm: "
        f"{f['picked_at_executed_stops']} of {f['planned_at_executed_stops']} planned "
        f"at the {f['executed_stops']} stops executed (--execute-every "
        f"{doc['execute_every']}). Fruits planned at two stops: {f['planned_twice']}. "
        f"False detections rejected: {f['false_detections']}.",
    ]


def _sections(doc: dict) -> list[tuple[str, list]]:
    """(heading, items) where an item is a paragraph (str) or a table (header, rows)."""
    f = doc["figures"]
    counts, by_cat, by_row = _count_tables(f)
    times, through = _time_tables(f)
    outcomes = (["outcome", "fruits"], [[k, v] for k, v in sorted(f["outcomes"].items())])
    failed = [f"{x['stop']}: {x['reason']}" for x in f["stops_failed"]]
    return [
        ("Block", _block_items(doc, counts)),
        ("Outcomes", [outcomes]),
        ("By category", [by_cat]),
        ("By row", [by_row]),
        (
            "Times and throughput",
            [
                times,
                through,
                "P_k planning wall time of stop k on one worker (views, detections, "
                "localisation, plan), A_k its arm (motion) time, D_k = d_k / platform speed "
                "the drive from the stop before. The arm's moves to its camera views are not "
                "timed.",
            ],
        ),
        ("Failed stops", failed or ["none"]),
        ("Misses along the rows", ["misses.png"]),
    ]


def _md_table(header, rows) -> str:
    lines = ["| " + " | ".join(map(str, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_f(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _html_table(header, rows) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_f(v))}</td>" for v in row) + "</tr>" for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def write_report(doc: dict, out: Path, *, plot: bool = True) -> list[str]:
    """Write the report files into ``out``; their names."""
    out = Path(out)
    names = ["block.json", "report.md", "report.html"]
    (out / "block.json").write_text(json.dumps(to_jsonable(doc), indent=1) + "\n")
    png = out / "misses.png"
    if plot:
        from planning.block.plots import plot_misses
        from planning.block.spec import BlockSpec

        plot_misses(doc["figures"], doc["stops"], BlockSpec(**_spec_fields(doc)), png)
        names.append("misses.png")
    md = ["# Orchard block harvest simulation", ""]
    page = [
        "<!doctype html><html><head><meta charset='utf-8'><title>block report</title>",
        "<style>body{font-family:sans-serif;max-width:70em;margin:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px}"
        "</style></head><body><h1>Orchard block harvest simulation</h1>",
    ]
    for heading, items in _sections(doc):
        md += [f"## {heading}", ""]
        page.append(f"<h2>{html.escape(heading)}</h2>")
        for item in items:
            if isinstance(item, tuple):
                md += [_md_table(*item), ""]
                page.append(_html_table(*item))
            elif item == "misses.png":
                if plot:
                    md += ["![misses along the rows](misses.png)", ""]
                    data = base64.b64encode(png.read_bytes()).decode()
                    page.append(
                        f"<img alt='misses along the rows' src='data:image/png;base64,"
                        f"{data}' style='max-width:100%'>"
                    )
            else:
                md += [item, ""]
                page.append(f"<p>{html.escape(item)}</p>")
    page.append("</body></html>")
    (out / "report.md").write_text("\n".join(md))
    (out / "report.html").write_text("\n".join(page) + "\n")
    return names


def _spec_fields(doc: dict) -> dict:
    block = dict(doc["block"])
    if block.get("drop") is not None:
        block["drop"] = tuple(block["drop"])
    block["scenes"] = tuple(block.get("scenes") or ())
    return block
