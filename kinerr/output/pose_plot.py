"""A picture of planned poses: the robot in each pose, faint, over one another (PNG).

``kinerr plan-poses --plot FILE.png``. Each pose is the chain of frame origins
``{0} -> {1} -> ... -> {n+1}`` (the stick figure of ``kinerr plot``), drawn faint so that
where many poses pass the picture is darker, with the target point(s) of the pose; the cell
(:class:`~kinerr.analysis.calibration.cell.CellConstraints`) is drawn with it: the floor as a
faint plane, the workspace box as its edges, the instrument as a star with a faint line of
sight to each target. Every coordinate is in ``{0}``, mm; matplotlib (Agg, headless), equal
scales on the three axes. Nothing is computed here: the frames come from
:func:`~kinerr.analysis.calibration.cell.pose_frames`.
"""

from __future__ import annotations

import io
from itertools import product

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from kinerr.analysis.calibration.cell import CellConstraints, PoseFrames

from .robot_figure import VIEW_ELEVATION, _cube_limits

_DPI = 110
#: Opacity of one pose's chain, and of its targets.
POSE_ALPHA = 0.25
CHAIN_COLOUR = "#333333"
TARGET_COLOUR = "#1f77b4"
CELL_COLOUR = "#d62728"
INSTRUMENT_COLOUR = "#2ca02c"
#: Azimuth (deg) of the view: oblique, the poses being all around the base.
VIEW_AZIMUTH = -60.0


def _box_edges(box) -> list[np.ndarray]:
    """The 12 edges of the box ((xmin, xmax), (ymin, ymax), (zmin, zmax)), each (2, 3)."""
    corners = np.array(list(product(*box)))  # index bits: x, y, z
    edges = []
    for i, j in product(range(8), range(8)):
        if i < j and bin(i ^ j).count("1") == 1:
            edges.append(corners[[i, j]])
    return edges


def poses_figure(frames: PoseFrames, title: str, cell: CellConstraints | None = None) -> Figure:
    """The poses of ``frames`` over one another, with the cell of ``cell``, as a matplotlib figure."""
    cell = CellConstraints() if cell is None else cell
    figure = Figure(figsize=(8, 7.5), layout="constrained")
    ax = figure.add_subplot(projection="3d")
    for origins, targets in zip(frames.origins, frames.targets):
        ax.plot(*origins.T, "-", color=CHAIN_COLOUR, alpha=POSE_ALPHA, linewidth=1.6, marker="o", markersize=2.5)
        ax.plot(*targets.T, "o", color=TARGET_COLOUR, alpha=min(1.0, 2 * POSE_ALPHA), markersize=3)
    everything = [frames.origins.reshape(-1, 3), frames.targets.reshape(-1, 3)]
    if cell.box is not None:
        for edge in _box_edges(cell.box):
            ax.plot(*edge.T, "--", color=CELL_COLOUR, linewidth=1.0)
        everything.append(np.array(list(product(*cell.box))))
    if cell.instrument is not None:
        instrument = np.array(cell.instrument)
        ax.plot(*instrument.reshape(1, 3).T, "*", color=INSTRUMENT_COLOUR, markersize=14)
        for targets in frames.targets:
            for p in targets:
                ax.plot(*np.stack([instrument, p]).T, "-", color=INSTRUMENT_COLOUR, alpha=0.08, linewidth=0.8)
        everything.append(instrument.reshape(1, 3))
    points = np.vstack(everything)
    centre, half = _cube_limits(points)
    if cell.floor is not None:
        lo = centre[:2] - half
        hi = centre[:2] + half
        xx, yy = np.meshgrid([lo[0], hi[0]], [lo[1], hi[1]])
        ax.plot_surface(xx, yy, np.full_like(xx, cell.floor), color=CELL_COLOUR, alpha=0.12, shade=False)
        points = np.vstack([points, [[centre[0], centre[1], cell.floor]]])
        centre, half = _cube_limits(points)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=VIEW_ELEVATION, azim=VIEW_AZIMUTH)
    ax.set_xlabel("x0 (mm)")
    ax.set_ylabel("y0 (mm)")
    ax.set_zlabel("z0 (mm)")
    ax.set_title(title, fontsize=10)
    Line = matplotlib.lines.Line2D
    handles = [
        Line([], [], color=CHAIN_COLOUR, alpha=0.6, linewidth=1.6, label=f"{frames.origins.shape[0]} poses"),
        Line([], [], color=TARGET_COLOUR, marker="o", linestyle="", label="target"),
    ]
    if cell.box is not None:
        handles.append(Line([], [], color=CELL_COLOUR, linestyle="--", label="workspace box"))
    if cell.floor is not None:
        handles.append(Line([], [], color=CELL_COLOUR, alpha=0.3, linewidth=6, label=f"floor z = {cell.floor:g} mm"))
    if cell.instrument is not None:
        handles.append(Line([], [], color=INSTRUMENT_COLOUR, marker="*", linestyle="", label="instrument"))
    ax.legend(handles=handles, loc="upper left", fontsize="small")
    return figure


def poses_png(frames: PoseFrames, title: str, cell: CellConstraints | None = None) -> bytes:
    """The picture of :func:`poses_figure` as PNG bytes (plain text: no mathtext in the title)."""
    with matplotlib.rc_context({"text.parse_math": False, "text.usetex": False}):
        figure = poses_figure(frames, title, cell)
        FigureCanvasAgg(figure)
        buffer = io.BytesIO()
        figure.savefig(buffer, format="png", dpi=_DPI, metadata={"Software": None})
    return buffer.getvalue()


__all__ = ["poses_figure", "poses_png"]
