"""A picture of the robot: the chain as a 3D stick figure (PNG, SVG, HTML).

:func:`robot_figure` turns the frames of :func:`kinerr.numeric.frames.chain_frames`
into the lines a picture draws, kept as data (:class:`RobotFigure`): the frame
origins ``{0}..{n+1}`` joined by links, the joint axes ``a_i = R(0,i) k_i`` as
short arrows from the origins of ``{1}..{n}``, the x, y, z directions of every
frame (red, green, blue) and the labels ``{0}..{n+1}``; with ``real``, the real
chain overlaid with its deviations times ``K`` (:attr:`ChainFrames.exaggeration`):
drawn origins ``p_nom + K (p_real - p_nom)`` and axes ``a_nom + K (a_real - a_nom)``,
re-normalised. Every coordinate is in frame ``{0}``, mm.

:func:`figure_png` and :func:`figure_svg` draw it with matplotlib (Agg, headless;
equal scales on the three axes), :func:`figure_html` with Plotly as one HTML file
with plotly.js inline (no network: it can be rotated and zoomed offline).
Nothing is computed here beyond the lengths of the arrows.
"""

from __future__ import annotations

import functools
import io
import json
import re
from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.backends.backend_svg import FigureCanvasSVG
from matplotlib.figure import Figure

from kinerr.numeric.frames import ChainFrames

_DPI = 110
#: Arrow length of a joint axis, and of a frame's x, y, z directions, as
#: fractions of the chain's size (largest distance of an origin from the base).
AXIS_FRACTION = 0.14
TRIAD_FRACTION = 0.08
#: Colours of the x, y, z directions of a frame, of the nominal chain and of the real one.
TRIAD_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")
NOMINAL_COLOUR = "#333333"
REAL_COLOUR = "#ff7f0e"
AXIS_COLOUR = "#9467bd"
#: Elevation (deg) of the static views, and the turn (deg) of their azimuth away
#: from the exact side view (so that depth still shows).
VIEW_ELEVATION = 20.0
VIEW_TURN = -25.0
#: Labels of origins closer than this fraction of the size are written together.
_SAME_PLACE = 1e-3


@dataclass(frozen=True)
class Polyline:
    """One line of the picture: ``points`` (k, 3) in ``{0}``, mm.

    ``kind`` is ``"chain"`` (the links), ``"axis"`` (a joint axis arrow, from the
    joint's origin to its tip) or ``"triad"`` (the x, y or z direction of a frame);
    ``chain`` is ``"nominal"`` or ``"real"``; ``frame`` the frame or joint index."""

    name: str
    kind: str
    chain: str
    frame: int
    points: np.ndarray
    colour: str
    dashed: bool = False


@dataclass(frozen=True)
class RobotFigure:
    """What a picture of the robot draws: ``polylines``, ``labels`` as (text,
    position (3,)), a ``title`` and, with the real chain, its ``caption``."""

    title: str
    polylines: tuple
    labels: tuple
    caption: str
    frames: ChainFrames

    def lines(self, kind: str, chain: str = "nominal") -> list[Polyline]:
        return [p for p in self.polylines if p.kind == kind and p.chain == chain]


def _format_factor(k: float) -> str:
    return f"{k:g}"


def robot_figure(frames: ChainFrames, title: str, real: bool = False) -> RobotFigure:
    """The lines and labels of the picture of ``frames`` (see the module); with
    ``real`` the real chain too, captioned ``"real chain, deviations x K"``."""
    size = max(frames.size, 1.0)
    axis_length, triad_length = AXIS_FRACTION * size, TRIAD_FRACTION * size
    n = frames.nominal_axes.shape[0]
    lines = [Polyline("nominal chain", "chain", "nominal", 0, frames.nominal_origins, NOMINAL_COLOUR)]
    for i in range(1, n + 1):
        start = frames.nominal_origins[i]
        points = np.stack([start, start + axis_length * frames.nominal_axes[i - 1]])
        lines.append(Polyline(f"axis of joint {i}", "axis", "nominal", i, points, AXIS_COLOUR))
    for i in range(frames.n_frames):
        start = frames.nominal_origins[i]
        for c, (letter, colour) in enumerate(zip("xyz", TRIAD_COLOURS)):
            points = np.stack([start, start + triad_length * frames.nominal_rotations[i][:, c]])
            lines.append(Polyline(f"{{{i}}} {letter}", "triad", "nominal", i, points, colour))
    caption = ""
    if real:
        k = frames.exaggeration
        caption = f"real chain, deviations x {_format_factor(k)}"
        lines.append(Polyline(caption, "chain", "real", 0, frames.shown_origins, REAL_COLOUR, dashed=True))
        for i in range(1, n + 1):
            start = frames.shown_origins[i]
            points = np.stack([start, start + axis_length * frames.shown_axes[i - 1]])
            lines.append(Polyline(f"real axis of joint {i}", "axis", "real", i, points, REAL_COLOUR, dashed=True))
        last = frames.n_frames - 1
        for c, letter in enumerate("xyz"):
            start = frames.shown_origins[last]
            points = np.stack([start, start + triad_length * frames.shown_rotations[last][:, c]])
            lines.append(Polyline(f"real {{{last}}} {letter}", "triad", "real", last, points, REAL_COLOUR, True))
    return RobotFigure(title, tuple(lines), _labels(frames.nominal_origins, size), caption, frames)


def _labels(origins: np.ndarray, size: float) -> tuple:
    """``{i}`` at each origin; origins at the same place share one label ``{3} {4}``."""
    groups: list[list] = []
    for i, p in enumerate(origins):
        for group in groups:
            if np.linalg.norm(origins[group[0]] - p) <= _SAME_PLACE * size:
                group.append(i)
                break
        else:
            groups.append([i])
    offset = np.array([0.02, 0.02, 0.03]) * size
    return tuple((" ".join(f"{{{i}}}" for i in g), origins[g[0]] + offset) for g in groups)


# ------------------------------------------------------------------ matplotlib


def _plain_text(draw):
    """Plain text (robot names may hold ``$``), and SVG text kept as text (not paths)."""

    @functools.wraps(draw)
    def plain(*args, **kwargs):
        with matplotlib.rc_context({"text.parse_math": False, "text.usetex": False, "svg.fonttype": "none"}):
            return draw(*args, **kwargs)

    return plain


def _cube_limits(points: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    return (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1.0) * 1.08


def _side_view_azimuth(origins: np.ndarray) -> float:
    """Azimuth (deg) of a view square to the vertical plane through the base and the
    origin farthest from the z0 axis, so an arm's reach is seen side on; matplotlib's
    -60 deg when every origin is on the z0 axis."""
    reach = origins[:, :2]
    far = reach[int(np.argmax(np.linalg.norm(reach, axis=1)))]
    if np.linalg.norm(far) < 1e-9 * max(float(np.abs(origins).max()), 1.0):
        return -60.0
    return float(np.degrees(np.arctan2(far[1], far[0]))) - 90.0 + VIEW_TURN


def matplotlib_figure(picture: RobotFigure) -> Figure:
    """The picture as a matplotlib figure (3D axes, equal scales, mm)."""
    figure = Figure(figsize=(8, 7.5), layout="constrained")
    ax = figure.add_subplot(projection="3d")
    for line in picture.polylines:
        p = line.points
        style = "--" if line.dashed else "-"
        if line.kind == "chain":
            ax.plot(p[:, 0], p[:, 1], p[:, 2], style, color=line.colour, linewidth=2.6, marker="o", markersize=4)
        elif line.kind == "axis":
            d = p[1] - p[0]
            ax.quiver(*p[0], *d, color=line.colour, linewidth=1.8, arrow_length_ratio=0.25, linestyle=style)
        else:
            ax.plot(p[:, 0], p[:, 1], p[:, 2], style, color=line.colour, linewidth=1.3)
    for text, position in picture.labels:
        ax.text(*position, text, fontsize=9, color="black")
    everything = np.vstack([line.points for line in picture.polylines])
    centre, half = _cube_limits(everything)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=VIEW_ELEVATION, azim=_side_view_azimuth(picture.frames.nominal_origins))
    ax.set_xlabel("x0 (mm)")
    ax.set_ylabel("y0 (mm)")
    ax.set_zlabel("z0 (mm)")
    ax.set_title(picture.title, fontsize=10)
    handles = [
        matplotlib.lines.Line2D([], [], color=NOMINAL_COLOUR, linewidth=2.6, label="nominal chain"),
        matplotlib.lines.Line2D([], [], color=AXIS_COLOUR, linewidth=1.8, label="joint axes"),
        *(matplotlib.lines.Line2D([], [], color=c, label=f"frame {a}") for a, c in zip("xyz", TRIAD_COLOURS)),
    ]
    if picture.caption:
        handles.insert(1, matplotlib.lines.Line2D([], [], color=REAL_COLOUR, linestyle="--", label=picture.caption))
    ax.legend(handles=handles, loc="upper left", fontsize="small")
    return figure


@_plain_text
def figure_png(picture: RobotFigure) -> bytes:
    """The picture as PNG bytes."""
    figure = matplotlib_figure(picture)
    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=_DPI, metadata={"Software": None})
    return buffer.getvalue()


@_plain_text
def figure_svg(picture: RobotFigure) -> str:
    """The picture as SVG text (its labels as text)."""
    figure = matplotlib_figure(picture)
    FigureCanvasSVG(figure)
    buffer = io.StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None, "Creator": None})
    return buffer.getvalue()


# ------------------------------------------------------------------ Plotly


def plotly_figure(picture: RobotFigure):
    """The picture as a Plotly figure: one ``scatter3d`` trace per polyline (in
    the order of :attr:`RobotFigure.polylines`, named as they are), then one of
    the labels."""
    import plotly.graph_objects as go

    figure = go.Figure()
    shown_in_legend: set = set()
    for line in picture.polylines:
        p = line.points
        group = {"chain": line.name, "axis": f"{line.chain} joint axes", "triad": f"{line.chain} frames"}[line.kind]
        width = {"chain": 6, "axis": 5, "triad": 3}[line.kind]
        figure.add_trace(
            go.Scatter3d(
                x=p[:, 0].tolist(),
                y=p[:, 1].tolist(),
                z=p[:, 2].tolist(),
                mode="lines+markers" if line.kind == "chain" else "lines",
                name=group,
                legendgroup=group,
                showlegend=group not in shown_in_legend,
                line={"color": line.colour, "width": width, "dash": "dash" if line.dashed else "solid"},
                marker={"size": 3, "color": line.colour},
                hovertext=line.name,
                hoverinfo="text+x+y+z",
            )
        )
        shown_in_legend.add(group)
    positions = np.array([position for _, position in picture.labels])
    figure.add_trace(
        go.Scatter3d(
            x=positions[:, 0].tolist(),
            y=positions[:, 1].tolist(),
            z=positions[:, 2].tolist(),
            mode="text",
            text=[text for text, _ in picture.labels],
            name="frame labels",
            showlegend=False,
            hoverinfo="skip",
        )
    )
    title = picture.title + (f"<br><sup>{picture.caption}</sup>" if picture.caption else "")
    figure.update_layout(
        title={"text": title},
        scene={
            "aspectmode": "data",
            "xaxis": {"title": {"text": "x0 (mm)"}},
            "yaxis": {"title": {"text": "y0 (mm)"}},
            "zaxis": {"title": {"text": "z0 (mm)"}},
        },
        margin={"l": 0, "r": 0, "t": 60, "b": 0},
        height=640,
        legend={"x": 0, "y": 1},
        template="plotly_white",
    )
    return figure


def figure_html(picture: RobotFigure) -> str:
    """The picture as one HTML page, plotly.js inline: no network needed to view,
    rotate or zoom it."""
    return plotly_figure(picture).to_html(
        full_html=True, include_plotlyjs=True, config={"displaylogo": False}, div_id="kinerr-robot"
    )


def figure_div(picture: RobotFigure, div_id: str) -> str:
    """The picture as an HTML ``<div>`` with its script, for a page that holds
    plotly.js once already (:func:`plotly_script`)."""
    return plotly_figure(picture).to_html(
        full_html=False, include_plotlyjs=False, config={"displaylogo": False}, div_id=div_id
    )


def plotly_script() -> str:
    """plotly.js itself, inline, as one ``<script>`` element."""
    from plotly.offline import get_plotlyjs

    return f'<script type="text/javascript">{get_plotlyjs()}</script>'


def figure_data(html_text: str, div_id: str = "kinerr-robot") -> list:
    """The traces of the figure written by :func:`figure_html` or :func:`figure_div`,
    read back from the page (for checking what a file shows)."""
    match = re.search(r"Plotly\.newPlot\(\s*" + re.escape(json.dumps(div_id)) + r",\s*", html_text)
    if match is None:
        raise ValueError(f"no Plotly figure {div_id!r} in the page")
    data, _ = json.JSONDecoder().raw_decode(html_text, match.end())
    return data
