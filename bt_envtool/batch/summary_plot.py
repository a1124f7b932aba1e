"""``OUT/summary.png``: the share of correct outcomes per family with its 95 % Wilson
interval, and the failed episodes per error code.

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no display, no global
state), so it works headless and in Ray workers alike.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

FIGURE_SIZE_IN = (11.0, 4.5)
DPI = 100


def write_summary_png(summary: Mapping[str, Any], path: Path) -> Path:
    """Draw the two panels of ``summary`` (see :func:`bt_envtool.batch.summary.build_summary`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=FIGURE_SIZE_IN, dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    left, right = figure.subplots(1, 2, width_ratios=[1.0, 1.2])
    _families(left, summary)
    _failures(right, summary)
    figure.suptitle(f"{summary['episodes']} episodes")
    figure.savefig(path)
    return path


def _families(axes: Any, summary: Mapping[str, Any]) -> None:
    shares = {name: f["correct"] for name, f in summary["per_family"].items()}
    shares["all"] = summary["correct"]
    labelled = {name: s for name, s in shares.items() if s["trials"]}
    names = list(labelled)
    rates = [labelled[n]["rate"] for n in names]
    below = [labelled[n]["rate"] - labelled[n]["wilson95_low"] for n in names]
    above = [labelled[n]["wilson95_high"] - labelled[n]["rate"] for n in names]
    colours = ["#4c72b0"] * (len(names) - 1) + ["#55a868"] if names else []
    axes.bar(names, rates, yerr=[below, above], capsize=4, color=colours)
    for x, name in enumerate(names):
        share = labelled[name]
        label_y = min(share["rate"] + 0.02, 0.97)
        axes.annotate(f"{share['successes']}/{share['trials']}", (x + 0.05, label_y), fontsize=8)
    axes.set_ylim(0.0, 1.05)
    axes.set_ylabel("correct outcome (95% Wilson interval)")
    axes.set_title("correct per family")
    axes.tick_params(axis="x", labelrotation=30)
    if not names:
        axes.text(0.5, 0.5, "no labelled episodes", ha="center", va="center", transform=axes.transAxes)


def _failures(axes: Any, summary: Mapping[str, Any]) -> None:
    from matplotlib.ticker import MaxNLocator

    counts: dict[str, int] = {}
    for group in summary["failures"]:
        counts[group["code"]] = counts.get(group["code"], 0) + int(group["count"])
    codes = sorted(counts, key=lambda c: (counts[c], c))
    axes.barh(codes, [counts[c] for c in codes], color="#c44e52")
    axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes.set_xlabel("failed episodes")
    axes.set_title("failures by error code")
    if not codes:
        axes.text(0.5, 0.5, "no failures", ha="center", va="center", transform=axes.transAxes)
