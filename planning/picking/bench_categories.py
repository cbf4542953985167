"""``bench orchard`` figures per fruit category, their table and the success PNG.

One record per fruit (:func:`fruit_record`); :func:`by_category` sums them up. A fruit without
a category (the sparse canopy) counts as ``uncategorised``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arm.benchmark import format_table, median

ORDER = ("isolated", "cluster", "against_branch", "interior", "uncategorised")


def fruit_record(fruit, plan_entry: dict, reachable: bool, hard: int, soft: list) -> dict:
    """One fruit's bench record (``soft``: its :class:`SoftContact` list)."""
    return {
        "id": fruit.id,
        "category": fruit.category or "uncategorised",
        "reachable": bool(reachable),
        "status": plan_entry["status"],
        "reason": plan_entry["reason"],
        "planning_ms": 1000 * plan_entry["planning_time_s"],
        "arm_s": plan_entry["motion_time_s"] if plan_entry["status"] == "planned" else None,
        "hard_contact_segments": hard,
        "soft_contacts": [c.to_dict() for c in soft],
        "soft_breaking_rules": sum(not c.within_rules for c in soft),
    }


def by_category(records: list[dict]) -> dict[str, dict]:
    """Per category: fruits, reachable, planned, planned of reachable and its fraction, hard
    contact segments, soft contacts (count, max depth [m], max TCP speed [m/s], breaking the
    rules), arm time [s] mean per planned fruit, planning time [ms] mean and median."""
    out: dict[str, dict] = {}
    names = [c for c in ORDER if any(r["category"] == c for r in records)]
    for name in [*names, "all"]:
        rs = [r for r in records if name in ("all", r["category"])]
        planned = [r for r in rs if r["status"] == "planned"]
        reach = [r for r in rs if r["reachable"]]
        hit = sum(1 for r in reach if r["status"] == "planned")
        soft = [c for r in rs for c in r["soft_contacts"]]
        arm = [r["arm_s"] for r in planned]
        ms = [r["planning_ms"] for r in rs]
        out[name] = {
            "fruits": len(rs),
            "reachable": len(reach),
            "planned": len(planned),
            "planned_reachable": hit,
            "planned_fraction_of_reachable": hit / len(reach) if reach else None,
            "hard_contact_segments": sum(r["hard_contact_segments"] for r in rs),
            "soft_contacts": len(soft),
            "soft_max_depth_m": max((c["max_depth_m"] for c in soft), default=0.0),
            "soft_max_tcp_speed_m_s": max((c["tcp_speed_m_s"] for c in soft), default=0.0),
            "soft_breaking_rules": sum(r["soft_breaking_rules"] for r in rs),
            "arm_s_mean": float(np.mean(arm)) if arm else None,
            "planning_ms_mean": float(np.mean(ms)) if ms else None,
            "planning_ms_median": median(ms) if ms else None,
        }
    return out


def category_table(stats: dict[str, dict]) -> str:
    """The per-category table printed by ``bench orchard``."""
    rows = []
    for name, s in stats.items():
        frac = s["planned_fraction_of_reachable"]
        rows.append(
            [
                name,
                s["fruits"],
                s["reachable"],
                s["planned"],
                f"{100 * frac:.1f}%" if frac is not None else "-",
                s["hard_contact_segments"],
                s["soft_contacts"],
                f"{1000 * s['soft_max_depth_m']:.1f}",
                f"{s['soft_max_tcp_speed_m_s']:.2f}",
                s["soft_breaking_rules"],
                f"{s['arm_s_mean']:.2f}" if s["arm_s_mean"] is not None else "-",
                f"{s['planning_ms_mean']:.0f}" if s["planning_ms_mean"] is not None else "-",
            ]
        )
    headers = [
        "category", "fruits", "reachable", "planned", "planned/reachable", "hard", "soft",
        "soft mm", "soft m/s", "soft bad", "arm s", "plan ms",
    ]  # fmt: skip
    return format_table(headers, rows)


def plot_categories(stats: dict[str, dict], path: str | Path, title: str) -> Path:
    """A PNG of reachable vs planned fruit per category, with the planned fraction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in stats if n != "all"] + ["all"]
    x = np.arange(len(names))
    reach = [stats[n]["reachable"] for n in names]
    hit = [stats[n]["planned_reachable"] for n in names]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.bar(x - 0.2, reach, 0.4, label="reachable", color="tab:gray")
    ax.bar(x + 0.2, hit, 0.4, label="planned (of reachable)", color="tab:green")
    for k, n in enumerate(names):
        frac = stats[n]["planned_fraction_of_reachable"]
        if frac is not None:
            ax.text(x[k] + 0.2, hit[k], f"{100 * frac:.0f}%", ha="center", va="bottom")
    ax.set_xticks(x, [n.replace("_", " ") for n in names])
    ax.set_ylabel("fruits")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
