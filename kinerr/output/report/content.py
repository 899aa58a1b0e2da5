"""What a report shows, computed: :class:`Report`, and the equations of the end
effector in frame ``{0}`` (:func:`model_equations`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from kinerr.analysis import SensitivityAnalysis, ToleranceAnalysis, TrajectoryResult
from kinerr.analysis.error_map import ErrorMap
from kinerr.analysis.trajectory import TrajectoryTorques
from kinerr.display import compact_form
from kinerr.numeric import Analysis, DynamicsAnalysis, Inputs
from kinerr.symbolic import QUANTITIES, KinematicModel

if TYPE_CHECKING:
    from ..robot_figure import RobotFigure


@dataclass(frozen=True)
class Equation:
    """One base-frame quantity's equations: ``components`` as (label, expression)
    and, in the compact form, the ``where`` definitions as (name, expression)."""

    quantity: str
    components: tuple
    where: tuple


@dataclass(frozen=True)
class Report:
    """Everything a report shows, computed."""

    model: KinematicModel
    inputs: Inputs
    equations: tuple
    equation_form: str
    analysis: Analysis
    sensitivity: SensitivityAnalysis
    tolerance: ToleranceAnalysis | None
    trajectory: TrajectoryResult | None
    plots: dict  # name -> PNG bytes
    calibration: dict | None = None  # a checked saved calibration result, or None
    dynamics: DynamicsAnalysis | None = None  # the torques at the example (robots with inertial data)
    torques: TrajectoryTorques | None = None  # the torques along the trajectory (idem)
    recursive: tuple = ()  # RecursiveForm of the kinematic model, then of the torques (robots with inertial data)
    picture: RobotFigure | None = None  # the robot at the example, nominal and real (deviations x K)
    error_map: ErrorMap | None = None  # |delta position| over two joints' ranges (robots of 2 joints or more)


def model_equations(model: KinematicModel, form: str) -> tuple:
    """The base-frame equations, ``form`` ``"compact"`` (sigma form) or ``"full"``;
    ``"recursive"``: none (the report shows the recursive form, ``Report.recursive``)."""
    if form == "recursive":
        return ()
    out = []
    for name in QUANTITIES:
        labels = [f"{a + 1}{b + 1}" for a in range(3) for b in range(3)] if name == "rotation" else ["x", "y", "z"]
        if form == "compact":
            cf = compact_form(model.sympy(name))
            entries, where = list(cf.expr), tuple(cf.where)
        else:
            entries, where = list(model.frame0[name]), ()
        out.append(Equation(name, tuple(zip(labels, entries)), where))
    return tuple(out)
