"""The dynamics section: the joint torques nominal, real and delta at the
example, and along the trajectory (robots with inertial data)."""

from __future__ import annotations

from kinerr.units import MM_PER_M

from .content import Report
from .markup import image, number, table


def dynamics_section(report: Report) -> str:
    d = report.dynamics
    if d is None:
        return ""
    units = ["N m" if r else "N" for r in report.model.robot.joint_is_revolute()]
    rows = [
        [str(i + 1), unit, f"{d.nominal['tau'][i]:.6f}", f"{d.real['tau'][i]:.6f}", number(d.delta["tau"][i])]
        for i, unit in enumerate(units)
    ]  # delta to 6 significant digits: it is often far below the torques' last fixed digit
    parts = [
        '<section id="dynamics"><h2>Dynamics: joint torques</h2>',
        f"<p>Newton-Euler inverse dynamics (rotor inertia and friction included) at the example "
        f"configuration and errors, gravity {d.inputs.g / MM_PER_M:g} m/s² along −z of {{0}}. "
        "The mass properties move with their link.</p>",
        table(["joint", "unit", "tau nominal", "tau real", "delta tau"], rows, 2),
        '<p class="note">delta tau = tau<sub>nominal</sub> − tau<sub>real</sub>; N m for revolute joints, '
        "N for prismatic ones.</p>",
    ]
    r = report.torques
    if r is not None:
        summary = r.summary()
        rows = [
            [
                joint,
                s["unit"],
                number(s["max_abs_tau_nominal"]),
                number(s["t_at_max_tau"], 4),
                number(s["max_abs_delta_tau"]),
                number(s["t_at_max_delta_tau"], 4),
                number(s["rms_delta_tau"]),
            ]
            for joint, s in summary.items()
        ]
        parts += [
            "<h3>Along the trajectory</h3>",
            table(
                ["joint", "unit", "max |tau nominal|", "at t (s)", "max |delta tau|", "at t (s)", "rms delta tau"],
                rows,
                2,
            ),
            image("torques", report.plots["torques"], "joint torques and delta tau along the trajectory"),
        ]
    parts.append("</section>")
    return "".join(parts)
