"""PNG plots of results (matplotlib, headless: no display, no pyplot state).

Each function takes a result object and returns the PNG file's bytes; nothing
is computed here beyond picking what to draw. Figures are built with
``matplotlib.figure.Figure`` and the Agg canvas directly, so no GUI backend
is ever selected and no global figure list is touched.

Legends have a fixed place (:data:`LEGEND_LOCATION`, or outside the axes):
matplotlib's ``loc="best"`` tests every candidate place against every point
drawn, which made plotting a million-sample trajectory take minutes; a fixed
place keeps the plots linear in the samples.
"""

from __future__ import annotations

import functools
import io

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from kinerr.analysis import ToleranceAnalysis, TrajectoryResult
from kinerr.analysis.error_map import ErrorMap
from kinerr.analysis.trajectory import TrajectoryTorques
from kinerr.numeric import DELTA_QUANTITIES, DELTA_UNITS, LABELS
from kinerr.units import MM_PER_M

_DPI = 110
#: Where a legend inside the axes goes (never ``"best"``: its cost grows with the points drawn).
LEGEND_LOCATION = "upper right"
_SHORT = {
    "position": "position",
    "orientation": "orientation",
    "v": "v",
    "omega": "w",
    "v_dot": "vd",
    "omega_dot": "wd",
}


def _plain_text(plot):
    """Draw every text of ``plot`` as plain text: titles and labels carry names from robot
    files (``$``, ``\\frac{``, ...) that matplotlib's mathtext would otherwise parse."""

    @functools.wraps(plot)
    def plain(*args, **kwargs):
        with matplotlib.rc_context({"text.parse_math": False, "text.usetex": False}):
            return plot(*args, **kwargs)

    return plain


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


@_plain_text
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


@_plain_text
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
        ax.legend(fontsize="small", loc=LEGEND_LOCATION)
    for ax in axes[3:]:
        ax.set_xlabel("t (s)")
    return _png(figure)


@_plain_text
def torques_png(result: TrajectoryTorques) -> bytes:
    """Per joint (one row of panels each), against time: ``tau`` of the nominal
    robot (solid) and the real one (dashed) on the left, ``delta tau = nominal -
    real`` on the right; N m for revolute joints, N for prismatic ones."""
    n = result.real.shape[1]
    figure = Figure(figsize=(12, 1.7 * n + 1.2), layout="constrained")
    axes = figure.subplots(n, 2, sharex=True, squeeze=False)
    figure.suptitle(f"{result.title}: joint torques along the trajectory, gravity {result.g / MM_PER_M:g} m/s^2")
    t = result.trajectory.t
    for i, unit in enumerate(result.units()):
        left, right = axes[i]
        left.plot(t, result.nominal[:, i], color="tab:blue", linewidth=1.2, label="nominal")
        left.plot(t, result.real[:, i], color="tab:orange", linestyle="--", linewidth=1, label="real")
        left.set_ylabel(f"tau{i + 1} ({unit})")
        right.plot(t, result.delta[:, i], color="tab:red", linewidth=1, label="delta = nominal - real")
        right.set_ylabel(f"delta tau{i + 1} ({unit})")
        for ax in (left, right):
            ax.grid(True, alpha=0.3)
    axes[0][0].set_title("tau: nominal and real")
    axes[0][1].set_title("delta tau = nominal - real")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    handles = [*axes[0][0].get_lines(), *axes[0][1].get_lines()]
    figure.legend(handles=handles, loc="outside lower center", ncols=3, fontsize="small")
    return _png(figure)


@_plain_text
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


@_plain_text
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


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def log_tick_label(value: float) -> str:
    """A log axis's tick label as plain text (no mathtext, which is drawn
    verbatim, ``$\\mathdefault{10^{0}}$``, when the plot's text is plain):
    ``%g`` from 0.001 to 1000 (``0.01``, ``2``, ``500``), else a power of ten
    with Unicode superscripts (``10⁻⁵``), other values ``%.2g`` (``3e+04``).

    >>> [log_tick_label(v) for v in (1.0, 0.02, 1e-5, 3e4)]
    ['1', '0.02', '10⁻⁵', '3e+04']
    """
    if value <= 0 or not np.isfinite(value):
        return ""
    if 1e-3 <= value <= 1e3:
        return f"{value:.3g}"
    exponent = int(np.floor(np.log10(value) + 1e-9))
    mantissa = value / 10.0**exponent
    power = "10" + str(exponent).translate(_SUPERSCRIPT)
    return power if abs(mantissa - 1) < 1e-6 else f"{value:.2g}"


def _plain_log_axis(axis) -> None:
    """Label a log axis (``ax.yaxis``) with :func:`log_tick_label`: the decades, and
    the minor ticks 2 and 5 of each decade as well when the axis spans at most
    two decades (else the minor ticks have no label)."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    def minor(value, _position):
        low, high = sorted(axis.get_view_interval())
        if low <= 0 or np.log10(high / low) > 2.0:
            return ""
        leading = round(value / 10.0 ** np.floor(np.log10(value) + 1e-9))
        return log_tick_label(value) if leading in (2, 5) else ""

    axis.set_major_locator(LogLocator(base=10.0))
    axis.set_major_formatter(FuncFormatter(lambda value, _position: log_tick_label(value)))
    axis.set_minor_locator(LogLocator(base=10.0, subs=np.arange(2, 10)))
    axis.set_minor_formatter(FuncFormatter(minor))


def _positive(values, floor: float) -> np.ndarray:
    """Values for a log axis: those below ``floor`` drawn at ``floor``."""
    return np.maximum(np.asarray(values, dtype=float), floor)


@_plain_text
def calibration_residuals_png(residuals: dict, rows: dict, title: str) -> bytes:
    """The residual distance of every pose before (registration only) and after
    calibration, against its data row, fit and held-out poses apart (log scale,
    its ticks labelled as plain text: :func:`log_tick_label`).

    ``residuals``: ``fit_before``, ``fit_after``, ``holdout_before``,
    ``holdout_after`` (mm, lists); ``rows``: ``fit`` and ``holdout`` (data rows).
    """
    return _png(calibration_residuals_figure(residuals, rows, title))


def calibration_residuals_figure(residuals: dict, rows: dict, title: str) -> Figure:
    """The figure of :func:`calibration_residuals_png` (draw it with plain text:
    ``text.parse_math`` off)."""
    figure = Figure(figsize=(10, 4.2), layout="constrained")
    ax = figure.subplots()
    values = np.concatenate([np.asarray(v, dtype=float) for v in residuals.values()])
    positive = values[values > 0]
    floor = float(positive.min()) / 2 if positive.size else 1e-12
    styles = {"fit": ("o", "tab:blue", "fit"), "holdout": ("^", "tab:orange", "held out")}
    for part, (marker, color, label) in styles.items():
        x = np.asarray(rows[part], dtype=float)
        if x.size == 0:
            continue
        before = _positive(residuals[f"{part}_before"], floor)
        after = _positive(residuals[f"{part}_after"], floor)
        ax.vlines(x, after, before, color="0.8", linewidth=0.8, zorder=1)
        ax.scatter(x, before, marker=marker, facecolors="none", edgecolors="0.45", label=f"{label}, before", zorder=2)
        ax.scatter(x, after, marker=marker, color=color, label=f"{label}, after", zorder=3)
    ax.set_yscale("log")
    _plain_log_axis(ax.yaxis)
    ax.set_xlabel("data row of the measurement file")
    ax.set_ylabel("residual distance (mm)")
    ax.set_title(title)
    ax.grid(True, which="both", axis="y", alpha=0.3)
    figure.legend(loc="outside lower center", ncols=4, fontsize="small")
    return figure


@_plain_text
def calibration_axes_png(vectors: dict, rows: dict, title: str, unit: str = "mm", labels=("x", "y", "z")) -> bytes:
    """The residual of every pose along each axis (one panel per axis, signed),
    before (registration only, hollow grey) and after calibration (filled),
    against its data row, fit and held-out poses apart.

    ``vectors``: ``fit_before``, ``fit_after``, ``holdout_before``,
    ``holdout_after``, each a list of ``[x, y, z]`` (``unit``); ``rows``: ``fit``
    and ``holdout`` (data rows); ``labels``: the panels' axis names.
    """
    figure = Figure(figsize=(10, 7.2), layout="constrained")
    axes = figure.subplots(3, 1, sharex=True)
    styles = {"fit": ("o", "tab:blue", "fit"), "holdout": ("^", "tab:orange", "held out")}
    for k, (ax, label) in enumerate(zip(axes, labels)):
        for part, (marker, color, name) in styles.items():
            x = np.asarray(rows[part], dtype=float)
            if x.size == 0:
                continue
            before = np.asarray(vectors[f"{part}_before"], dtype=float).reshape(-1, 3)[:, k]
            after = np.asarray(vectors[f"{part}_after"], dtype=float).reshape(-1, 3)[:, k]
            ax.scatter(
                x, before, s=14, marker=marker, facecolors="none", edgecolors="0.5", label=f"{name}, before", zorder=2
            )
            ax.scatter(x, after, s=14, marker=marker, color=color, label=f"{name}, after", zorder=3)
        ax.axhline(0.0, color="0.3", linewidth=0.8, zorder=1)
        ax.set_ylabel(f"{label} ({unit})")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("data row of the measurement file")
    axes[0].set_title(title)
    handles, names = axes[0].get_legend_handles_labels()
    figure.legend(handles, names, loc="outside lower center", ncols=4, fontsize="small")
    return _png(figure)


@_plain_text
def calibration_histogram_png(residuals: dict, title: str) -> bytes:
    """Histogram of the residual distances after calibration, fit and held-out poses stacked."""
    figure = Figure(figsize=(7, 3.8), layout="constrained")
    ax = figure.subplots()
    sets = [
        (np.asarray(residuals[k], dtype=float), label, color)
        for k, label, color in (("fit_after", "fit", "tab:blue"), ("holdout_after", "held out", "tab:orange"))
        if len(residuals[k])
    ]
    count = sum(d.size for d, _, _ in sets)
    bins = int(np.clip(np.ceil(np.sqrt(count)), 5, 40))
    ax.hist(
        [d for d, _, _ in sets],
        bins=bins,
        stacked=True,
        color=[c for _, _, c in sets],
        label=[f"{label} ({d.size} poses)" for d, label, _ in sets],
    )
    ax.set_xlabel("residual distance after calibration (mm)")
    ax.set_ylabel("poses")
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize="small", loc=LEGEND_LOCATION)
    return _png(figure)


@_plain_text
def error_map_png(result: ErrorMap, title: str) -> bytes:
    """``|delta position|`` (mm, frame {0}) over the grid of two joints, as a colour
    map with its colour bar; the grid point of the largest value marked."""
    i, j = result.joints
    figure = Figure(figsize=(7.5, 5.8), layout="constrained")
    ax = figure.subplots()
    mesh = ax.pcolormesh(result.values_i, result.values_j, result.delta, shading="nearest", cmap="viridis")
    colour_bar = figure.colorbar(mesh, ax=ax)
    colour_bar.set_label("|delta position| (mm), delta = nominal - real, frame {0}")
    qi, qj, worst = result.worst
    ax.plot([qi], [qj], marker="x", color="red", markersize=10, linestyle="none", label=f"largest: {worst:.4g} mm")
    ax.legend(fontsize="small", loc=LEGEND_LOCATION)
    ax.set_xlabel(f"q{i} ({result.units[0]})")
    ax.set_ylabel(f"q{j} ({result.units[1]})")
    ax.set_title(title, fontsize="medium")
    return _png(figure)
