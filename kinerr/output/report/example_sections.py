"""The sections at the example configuration: nominal, real and delta of the
end effector, and the picture of the robot with the map of ``|delta position|``
over two joints."""

from __future__ import annotations

from kinerr.numeric import LABELS, UNITS

from .content import Report
from .markup import escape, image, number, table


def example_section(report: Report) -> str:
    a = report.analysis
    inp = a.inputs
    rows = []
    for name in ("position", "v", "omega", "v_dot", "omega_dot"):
        for k, axis in enumerate("xyz"):
            rows.append(
                [
                    LABELS[name] if k == 0 else "",
                    UNITS[name] if k == 0 else "",
                    axis,
                    f"{a.nominal[name][k]:.6f}",
                    f"{a.real[name][k]:.6f}",
                    f"{a.delta[name][k]:.6f}",
                ]
            )
    config = "; ".join(
        f"{label} = [{', '.join(number(v) for v in vec)}]"
        for label, vec in (("q", inp.q), ("qd", inp.qd), ("qdd", inp.qdd), ("dq", inp.dq))
    )
    return "".join(
        [
            '<section id="example"><h2>Example configuration: nominal, real, delta</h2>',
            f"<p>{escape(config)} (deg | mm, per s, per s²); errors"
            + (" (identified by the calibration: the real robot is the calibrated one)" if report.calibration else "")
            + ": "
            + f"{escape(', '.join(f'{k} = {number(v)}' for k, v in inp.errors))}.</p>",
            table(["quantity", "unit", "", "nominal", "real", "delta"], rows, 3),
            f"<p>Orientation error: angle of R<sub>nominal</sub><sup>T</sup> R<sub>real</sub> = "
            f"{a.delta['rotation_angle']:.6f} deg. delta = nominal − real.</p></section>",
        ]
    )


def picture_section(report: Report, interactive: bool) -> str:
    """The robot at the example (interactive, with its PNG beside it, or the PNG
    alone) and the map of ``|delta position|``."""
    picture = report.picture
    if picture is None:
        return ""
    from ..robot_figure import figure_div

    frames = picture.frames
    parts = [
        '<section id="picture"><h2>Picture of the robot</h2>',
        f"<p>The chain at the example configuration, every frame in {{0}} (mm): the origins of frames "
        f"{{0}}..{{{frames.n_frames - 1}}} joined by links (grey), the joint axes as arrows (purple), the x, y, z "
        f"of each frame (red, green, blue). The real chain (orange, dashed) has its deviations from the nominal "
        f"one drawn {number(frames.exaggeration)} times their size: drawn origins p<sub>nom</sub> + K "
        f"(p<sub>real</sub> − p<sub>nom</sub>), K = {number(frames.exaggeration)}; the largest deviation of "
        f"an origin is {number(frames.largest_deviation, 4)} mm.</p>",
    ]
    alt = f"the robot at the example, {picture.caption}"
    if interactive:
        parts += [
            '<p class="note">Drag to rotate, scroll to zoom.</p>',
            figure_div(picture, "kinerr-robot"),
            "<details><summary>Static picture (PNG)</summary>",
            image("robot", report.plots["robot"], alt),
            "</details>",
        ]
    else:
        parts.append(image("robot", report.plots["robot"], alt))
    m = report.error_map
    if m is not None:
        i, j = m.joints
        qi, qj, worst = m.worst
        bi, bj, best = m.best
        units = m.units
        parts += [
            "<h3>Where the robot is worst: |delta position| over two joints</h3>",
            f"<p>|p<sub>nominal</sub> − p<sub>real</sub>| (mm, frame {{0}}) on a {len(m.values_i)} &times; "
            f"{len(m.values_j)} grid of q{i} ({number(m.values_i[0])} … {number(m.values_i[-1])} {units[0]}) "
            f"and q{j} ({number(m.values_j[0])} … {number(m.values_j[-1])} {units[1]}), the other joints "
            f"and the errors as in the example. Largest {number(worst, 4)} mm at q{i} = {number(qi)} "
            f"{units[0]}, q{j} = {number(qj)} {units[1]}; smallest {number(best, 4)} mm at q{i} = "
            f"{number(bi)} {units[0]}, q{j} = {number(bj)} {units[1]}.</p>",
            image("error_map", report.plots["error_map"], f"|delta position| over q{i} and q{j}"),
        ]
    parts.append("</section>")
    return "".join(parts)
