"""A batch's summary: ``OUT/summary.json``, ``OUT/summary.md`` and the table on stdout
(``summary.png`` is drawn by :mod:`bt_envtool.batch.summary_plot`).

From the lines of ``results.jsonl`` (pure: no Ray, no SAPIEN):

* the share of correct outcomes (the intended one) overall and per family, with 95 %
  Wilson intervals; unlabelled episodes count in the totals, not in correctness;
* a confusion table, intended x actual outcome;
* failures grouped by error code and failing behaviour, each with its scenario names;
* median and p90 of simulated time, wall time and real-time factor;
* episodes per hour of the batch's wall clock (summed over resumed runs).
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bt_envtool.batch.failures import failure_of, is_failure
from bt_envtool.batch.results import read_results
from bt_envtool.batch.stats import percentile, proportion

SUMMARY_JSON, SUMMARY_MD, SUMMARY_PNG = "summary.json", "summary.md", "summary.png"
UNLABELLED = "unlabelled"
OUTCOME_ORDER = ("reached_goal", "infeasible_no_object", "fell", "timeout", "error", "stopped")
TIMED = ("sim_time_s", "wall_time_s", "rtf")

Record = Mapping[str, Any]


def _correctness(records: Sequence[Record]) -> dict[str, Any]:
    labelled = [r for r in records if r.get("correct") is not None]
    return proportion(sum(bool(r["correct"]) for r in labelled), len(labelled)).as_dict()


def _share_of(records: Sequence[Record], intended: str, actual: str) -> dict[str, Any]:
    chosen = [r for r in records if r.get("intended_outcome") == intended]
    return proportion(sum(r.get("outcome") == actual for r in chosen), len(chosen)).as_dict()


def confusion_table(records: Sequence[Record]) -> dict[str, Any]:
    """``{"intended": rows, "actual": columns, "counts": {row: {column: n}}}``; unlabelled
    episodes form the row ``unlabelled``."""
    counts: dict[str, Counter[str]] = defaultdict(Counter)
    for r in records:
        counts[r.get("intended_outcome") or UNLABELLED][str(r.get("outcome"))] += 1
    present = {outcome for row in counts.values() for outcome in row}
    columns = [o for o in OUTCOME_ORDER if o in present] + sorted(present - set(OUTCOME_ORDER))
    rows = [o for o in OUTCOME_ORDER if o in counts] + sorted(set(counts) - set(OUTCOME_ORDER) - {UNLABELLED})
    rows += [UNLABELLED] if UNLABELLED in counts else []
    return {
        "intended": rows,
        "actual": columns,
        "counts": {row: {col: counts[row][col] for col in columns} for row in rows},
    }


def failure_groups(records: Sequence[Record]) -> list[dict[str, Any]]:
    """Failed episodes grouped by (code, behaviour), the largest group first."""
    groups: dict[tuple[str, str | None], list[str]] = defaultdict(list)
    for r in records:
        if is_failure(r):
            failure = failure_of(r)
            groups[(failure.code, failure.behaviour)].append(str(r.get("name")))
    ordered = sorted(groups.items(), key=lambda item: (-len(item[1]), item[0][0], item[0][1] or ""))
    return [
        {"code": code, "behaviour": behaviour, "count": len(names), "scenarios": sorted(names)}
        for (code, behaviour), names in ordered
    ]


def _spread(values: list[float]) -> dict[str, Any]:
    def rounded(value: float | None) -> float | None:
        return None if value is None else round(value, 3)

    return {"median": rounded(percentile(values, 50)), "p90": rounded(percentile(values, 90)), "n": len(values)}


def batch_clock(records: Sequence[Record]) -> dict[str, Any]:
    """Wall clock of the batch [s]: for each run of ``bt-envtool batch`` (a resumed batch
    has several) from its start to its last finished episode; and episodes per hour."""
    finished: dict[float, float] = {}
    count = 0
    for r in records:
        start, end = r.get("batch_started_at"), r.get("finished_at")
        if isinstance(start, int | float) and isinstance(end, int | float):
            finished[float(start)] = max(finished.get(float(start), float(start)), float(end))
            count += 1
    wall = sum(end - start for start, end in finished.items())
    per_hour = round(count / wall * 3600.0, 1) if wall > 0 else None
    return {"wall_s": round(wall, 1), "runs": len(finished), "episodes_per_hour": per_hour}


def build_summary(records: Sequence[Record]) -> dict[str, Any]:
    """The summary of a batch's records (see the module docstring)."""
    families = sorted({str(r.get("family") or "unknown") for r in records})
    per_family = {}
    for family in families:
        chosen = [r for r in records if str(r.get("family") or "unknown") == family]
        per_family[family] = {
            "episodes": len(chosen),
            "correct": _correctness(chosen),
            "outcomes": dict(Counter(str(r.get("outcome")) for r in chosen)),
        }
    outcomes = Counter(str(r.get("outcome")) for r in records)
    times = {key: _spread([float(r[key]) for r in records if isinstance(r.get(key), int | float)]) for key in TIMED}
    return {
        "episodes": len(records),
        "correct": _correctness(records),
        "outcomes": dict(outcomes),
        "reached_goal_rate_solvable": _share_of(records, "reached_goal", "reached_goal"),
        "infeasible_correct_rate": _share_of(records, "infeasible_no_object", "infeasible_no_object"),
        "error_outcomes": outcomes.get("error", 0),
        "timeout_outcomes": outcomes.get("timeout", 0),
        "per_family": per_family,
        "confusion": confusion_table(records),
        "failures": failure_groups(records),
        "times": times,
        "batch": batch_clock(records),
    }


# --- text ---------------------------------------------------------------------------------
def _rate_cells(share: Mapping[str, Any]) -> list[str]:
    if not share["trials"]:
        return [f"0/{share['trials']}", "-", "-"]
    return [
        f"{share['successes']}/{share['trials']}",
        f"{share['rate']:.2f}",
        f"[{share['wilson95_low']:.2f}, {share['wilson95_high']:.2f}]",
    ]


def _family_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    rows = [[family, str(f["episodes"]), *_rate_cells(f["correct"])] for family, f in summary["per_family"].items()]
    rows.append(["all", str(summary["episodes"]), *_rate_cells(summary["correct"])])
    return rows


def _confusion_rows(summary: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    confusion = summary["confusion"]
    header = ["intended \\ actual", *confusion["actual"]]
    rows = [[row, *(str(confusion["counts"][row][c]) for c in confusion["actual"])] for row in confusion["intended"]]
    return header, rows


def _time_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    def cell(value: float | None) -> str:
        return "-" if value is None else f"{value:.2f}"

    names = {"sim_time_s": "sim time [s]", "wall_time_s": "wall time [s]", "rtf": "real-time factor"}
    return [[names[k], cell(v["median"]), cell(v["p90"])] for k, v in summary["times"].items()]


def _aligned(header: list[str], rows: list[list[str]]) -> list[str]:
    """Columns padded to their widest cell: the first left-aligned, the others right."""
    table = [header, *rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(header))]
    lines = []
    for r in table:
        cells = [c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))]
        lines.append("  ".join(cells).rstrip())
    return lines


def _markdown(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    return lines + ["| " + " | ".join(r) + " |" for r in rows]


def _closing_line(summary: Mapping[str, Any]) -> str:
    clock = summary["batch"]
    per_hour = clock["episodes_per_hour"]
    rate = "-" if per_hour is None else f"{per_hour:.1f}"
    return (
        f"{summary['episodes']} episodes in {clock['wall_s']:.0f} s of batch wall clock: {rate} episodes/hour; "
        f"{summary['error_outcomes']} error, {summary['timeout_outcomes']} timeout"
    )


def _failure_lines(summary: Mapping[str, Any], bullet: str) -> list[str]:
    lines = []
    for group in summary["failures"]:
        where = f" in {group['behaviour']}" if group["behaviour"] else ""
        lines.append(f"{bullet}{group['code']}{where}: {group['count']} ({', '.join(group['scenarios'])})")
    return lines or [f"{bullet}none"]


def summary_text(summary: Mapping[str, Any]) -> str:
    """The table for a terminal: correctness per family, the confusion table, failures, times."""
    family_header = ["family", "episodes", "correct", "rate", "95% Wilson"]
    lines = [*_aligned(family_header, _family_rows(summary)), ""]
    lines += [*_aligned(*_confusion_rows(summary)), "", "failures (code in behaviour: count (scenarios)):"]
    lines += [*_failure_lines(summary, "  "), ""]
    lines += [*_aligned(["", "median", "p90"], _time_rows(summary)), _closing_line(summary)]
    return "\n".join(lines) + "\n"


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """``summary.md``: the same content as :func:`summary_text` as Markdown tables."""
    lines = ["# Batch summary", "", "## Correct outcomes per family (95 % Wilson interval)", ""]
    lines += _markdown(["family", "episodes", "correct", "rate", "95% Wilson"], _family_rows(summary))
    lines += ["", "## Intended x actual outcome", "", *_markdown(*_confusion_rows(summary))]
    lines += ["", "## Failures by error code and behaviour", "", *_failure_lines(summary, "- ")]
    lines += ["", "## Times", "", *_markdown(["", "median", "p90"], _time_rows(summary))]
    lines += ["", _closing_line(summary), ""]
    return "\n".join(lines)


def write_summary(out: Path) -> tuple[dict[str, Any], str]:
    """Summarise ``OUT/results.jsonl`` into ``summary.json``, ``summary.md`` and
    ``summary.png``; returns the summary and its text table."""
    from bt_envtool.batch.summary_plot import write_summary_png

    summary = build_summary(read_results(out))
    (out / SUMMARY_JSON).write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    (out / SUMMARY_MD).write_text(summary_markdown(summary))
    write_summary_png(summary, out / SUMMARY_PNG)
    return summary, summary_text(summary)
