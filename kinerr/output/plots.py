"""PNG plots of results (matplotlib, headless: no display, no pyplot state).

Each function takes a result object and returns the PNG file's bytes; nothing
is computed here beyond picking what to draw. Figures are built with
``matplotlib.figure.Figure`` and the Agg canvas directly, so no GUI backend
is ever selected and no global figure list is touched.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from kinerr.analysis import ToleranceAnalysis, TrajectoryResult
from kinerr.numeric import DELTA_QUANTITIES, DELTA_UNITS, LABELS

_DPI = 110
_SHORT = {
    "position": "position",
    "orientation": "orientation",
    "v": "v",
    "omega": "w",
    "v_dot": "vd",
    "omega_dot": "wd",
}


def _png(figure: Figure) -> bytes:
    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=_DPI, metadata={"Software": None})
    return buffer.getvalue()


def _grid(title: str) -> tuple[Figure, list]:
    figure = Figure(figsize=(12, 6.5), layout="constrained")
    axes = figure.subplots(2, 3, sharex=True).ravel().tolist()
    figure.suptitle(title)
    return figure, axes


def delta_norms_png(result: TrajectoryResult) -> bytes:
    """``|delta|`` of every quantity over time, one panel each."""
    figure, axes = _grid(f"{result.title}: |delta| along the trajectory (delta = nominal - real)")
    t = result.trajectory.t
    for ax, (name, size) in zip(axes, result.delta_norms.items()):
        ax.plot(t, size, color="tab:red")
        ax.set_title(f"|delta| {LABELS[name]}")
        ax.set_ylabel(DELTA_UNITS[name])
        ax.grid(True, alpha=0.3)
    for ax in axes[3:]:
        ax.set_xlabel("t (s)")
    return _png(figure)


def contributions_png(result: TrajectoryResult, count: int = 3) -> bytes:
    """The ``count`` largest error contributions ``|S_j e_j|`` of every quantity over time,
    with ``|delta|`` dashed for reference."""
    figure, axes = _grid(f"{result.title}: top {count} error sources along the trajectory, |S_j e_j|")
    t = result.trajectory.t
    delta_norms = result.delta_norms
    for ax, name in zip(axes, DELTA_QUANTITIES):
        for j in result.top_sources(name, count):
            e = result.errors[j]
            ax.plot(t, result.contributions[name][:, j], label=f"{e.name} = {result.values[j]:g} {e.unit}")
        ax.plot(t, delta_norms[name], color="0.4", linestyle="--", linewidth=1, label="|delta| (exact)")
        ax.set_title(LABELS[name])
        ax.set_ylabel(DELTA_UNITS[name])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    for ax in axes[3:]:
        ax.set_xlabel("t (s)")
    return _png(figure)


def sensitivity_png(names: list[str], contributions: np.ndarray, quantity: str, title: str) -> bytes:
    """Horizontal bars of ``|S_j e_j|`` for one quantity, largest on top."""
    figure = Figure(figsize=(7, 0.35 * len(names) + 1.2), layout="constrained")
    ax = figure.subplots()
    order = np.argsort(contributions)
    ax.barh([names[j] for j in order], contributions[order], color="tab:blue")
    ax.set_xlabel(f"|S_j e_j| ({DELTA_UNITS[quantity]})")
    ax.set_title(title)
    ax.grid(True, axis="x", alpha=0.3)
    return _png(figure)


def tolerance_png(analysis: ToleranceAnalysis) -> bytes:
    """Sampled maximum, 99th percentile and first-order worst case, per quantity (bars)."""
    figure = Figure(figsize=(12, 3.6), layout="constrained")
    axes = figure.subplots(1, len(DELTA_QUANTITIES))
    for ax, name in zip(axes, DELTA_QUANTITIES):
        stats = analysis.statistics[name]
        ax.bar(
            ["mean", "p99", "max", "bound"],
            [stats.mean, stats.p99, stats.max, analysis.worst_case[name]],
            color=["tab:blue", "tab:blue", "tab:red", "0.5"],
        )
        ax.set_title(_SHORT[name], fontsize="medium")
        ax.set_ylabel(DELTA_UNITS[name])
        ax.tick_params(axis="x", labelsize="small")
    figure.suptitle(f"|delta| over {analysis.samples} samples and the first-order worst case")
    return _png(figure)
