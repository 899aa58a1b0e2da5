"""The first-order error model: sensitivity of every delta to every error.

For the errors ``e = (e_1 .. e_m)`` of :func:`kinerr.numeric.evaluate.error_symbols`
(whatever the robot's error model) and a base-frame quantity ``f(e)`` of the
real robot (position, v, omega, v_dot, omega_dot, each 3x1 in ``{0}``), the
delta ``nominal - real = f(0) - f(e)`` is, to first order,

.. math::

    \\Delta f \\approx \\sum_j S_j\\, e_j, \\qquad
    S_j = \\frac{\\partial (f(0) - f(e))}{\\partial e_j}\\Big|_{e = 0}
        = -\\frac{\\partial f}{\\partial e_j}\\Big|_{e = 0}

and for the orientation, with the rotation vector ``theta`` of
:mod:`kinerr.numeric.deltas` (``[theta]x = log(R(0) R(e)^T)``, frame ``{0}``),

.. math::

    [S_{\\theta,j}]_\\times = R(0) \\Big(\\frac{\\partial R}{\\partial e_j}\\Big|_{e = 0}\\Big)^T .

The derivatives are symbolic (SymEngine ``diff`` of the model's expressions,
then ``e = 0``); they are functions of ``q, qd, qdd`` and the nominal
parameters only. ``S_j e_j`` is the *contribution* of error ``j``.

Units: ``S_j`` is in the delta's unit (mm, deg, mm/s, deg/s, mm/s^2,
deg/s^2) per the error's interface unit (deg for a revolute joint error, mm
otherwise); inside, the derivatives are taken in radians and mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import symengine as se

from kinerr.numeric import (
    DELTA_QUANTITIES,
    DELTA_UNITS,
    UNITS,
    Evaluator,
    Inputs,
    deltas,
    error_symbols,
    lambdify,
    outputs_from_rows,
    vee,
)
from kinerr.symbolic import QUANTITIES, KinematicModel

_ANGULAR = ("omega", "omega_dot")


@dataclass(frozen=True)
class FirstOrderModel:
    """Symbolic derivatives of the base-frame quantities at zero errors.

    Attributes
    ----------
    model : KinematicModel
    errors : tuple of ErrorSymbol
        The errors, in the order of ``model.symbols.errors``.
    jacobian : dict of str to symengine.Matrix
        For each name of :data:`kinerr.symbolic.model.QUANTITIES`, the matrix
        ``d f / d e`` at ``e = 0`` in internal units (rad, mm): one row per
        component (3, or 9 for ``rotation``, row by row), one column per error.
    """

    model: KinematicModel
    errors: tuple
    jacobian: dict


def first_order_model(model: KinematicModel) -> FirstOrderModel:
    """Differentiate every base-frame expression of ``model`` by every error, at zero errors.

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic.model import derive_model
    >>> fo = first_order_model(derive_model(load_robot("fanuc-lr-mate-100ib")))
    >>> fo.jacobian["v"].shape, fo.jacobian["rotation"].shape
    ((3, 10), (9, 10))
    """
    errors = error_symbols(model)
    zero = {e.symbol: se.Integer(0) for e in errors}
    jacobian = {}
    for name in QUANTITIES:
        components = list(model.frame0[name])
        jacobian[name] = se.Matrix(
            len(components), len(errors), [se.diff(f, e.symbol).subs(zero) for f in components for e in errors]
        )
    return FirstOrderModel(model=model, errors=errors, jacobian=jacobian)


class SensitivityEvaluator:
    """Numbers from a :class:`FirstOrderModel`, for batches of configurations.

    The derivatives are compiled once (SymEngine ``Lambdify``, common
    subexpressions shared) over the same argument rows as ``evaluator``, so
    the rows built by ``Evaluator.arguments`` serve both; the error columns
    of those rows are ignored (the derivatives are taken at ``e = 0``).
    """

    def __init__(self, first_order: FirstOrderModel, evaluator: Evaluator):
        self.first_order = first_order
        self.evaluator = evaluator
        self.errors = first_order.errors
        outputs = []
        for name in QUANTITIES:
            outputs.extend(first_order.jacobian[name])  # row by row
        backend = "llvm" if evaluator.backend == "llvm" else "lambda"
        self._function = lambdify(evaluator.args, outputs, backend=backend)
        self._to_internal = np.array([e.to_internal for e in self.errors])

    def sensitivities(self, arguments: np.ndarray) -> dict:
        """``S`` for each row of ``arguments``, interface units.

        Parameters
        ----------
        arguments : array, shape (N, len(evaluator.args)) or (len(args),)
            Argument rows of the evaluator (the error columns are not used).

        Returns
        -------
        dict of str to array, shape (N, 3, m)
            For each name of :data:`kinerr.numeric.deltas.DELTA_QUANTITIES`:
            ``S[:, :, j]`` is the change of ``nominal - real`` per unit of error ``j``.
        """
        rows = np.array(np.atleast_2d(arguments), dtype=float)
        rows[:, self.evaluator.error_columns] = 0.0
        m = len(self.errors)
        flat = np.atleast_2d(np.asarray(self._function(rows)))
        R_nominal = outputs_from_rows(self.evaluator.raw(rows))["rotation"]
        out, k = {}, 0
        for name in QUANTITIES:
            size = 9 if name == "rotation" else 3
            dfde = flat[:, k : k + size * m].reshape(-1, size, m) * self._to_internal
            k += size * m
            if name == "rotation":
                dR = dfde.reshape(-1, 3, 3, m)
                # R(0) dR_j^T for each error j: (N, m, 3, 3)
                product = np.einsum("nab,ncbj->njac", R_nominal, dR)
                out["orientation"] = np.degrees(np.swapaxes(vee(product), 1, 2))
            else:
                out[name] = -np.degrees(dfde) if name in _ANGULAR else -dfde
        return {name: out[name] for name in DELTA_QUANTITIES}


def error_values(evaluator: Evaluator, inputs: Inputs) -> np.ndarray:
    """The errors of ``inputs`` in the order of ``evaluator.errors``, interface units, shape (m,)."""
    row = evaluator.argument_vector(inputs, with_errors=True)
    return row[evaluator.error_columns] / np.array([e.to_internal for e in evaluator.errors])


@dataclass(frozen=True)
class SensitivityAnalysis:
    """The first-order error model at one configuration, beside the exact delta.

    Attributes
    ----------
    robot : str
    inputs : Inputs
    errors : tuple of ErrorSymbol
    values : array, shape (m,)
        The error values of ``inputs`` (deg or mm).
    sensitivity : dict of str to array, shape (3, m)
        ``S`` of each delta quantity, per unit of each error.
    exact : dict of str to array, shape (3,)
        The exact ``nominal - real`` (orientation: the rotation vector, deg).
    """

    robot: str
    inputs: Inputs
    errors: tuple
    values: np.ndarray
    sensitivity: dict
    exact: dict

    @property
    def contributions(self) -> dict:
        """``S_j e_j`` for every quantity, shape (3, m)."""
        return {name: S * self.values for name, S in self.sensitivity.items()}

    @property
    def linear(self) -> dict:
        """The linear prediction ``sum_j S_j e_j``, shape (3,)."""
        return {name: c.sum(axis=1) for name, c in self.contributions.items()}

    @property
    def difference(self) -> dict:
        """``exact - linear``: what the first-order model leaves out, shape (3,)."""
        linear = self.linear
        return {name: self.exact[name] - linear[name] for name in self.exact}

    def ranking(self, name: str) -> list[int]:
        """Error indices sorted by ``|S_j e_j|`` of quantity ``name``, largest first."""
        size = np.linalg.norm(self.contributions[name], axis=0)
        return [int(j) for j in np.argsort(-size, kind="stable")]

    def to_dict(self) -> dict:
        """JSON-ready form: for each quantity, the ranked contributions, the
        linear prediction, the exact delta and their difference."""
        contributions, linear, difference = self.contributions, self.linear, self.difference
        quantities = {}
        for name in DELTA_QUANTITIES:
            ranked = []
            for j in self.ranking(name):
                e = self.errors[j]
                ranked.append(
                    {
                        "error": e.name,
                        "unit": e.unit,
                        "value": float(self.values[j]),
                        "sensitivity": self.sensitivity[name][:, j].tolist(),
                        "sensitivity_unit": f"{DELTA_UNITS[name]} per {e.unit}",
                        "contribution": contributions[name][:, j].tolist(),
                        "norm": float(np.linalg.norm(contributions[name][:, j])),
                    }
                )
            quantities[name] = {
                "unit": DELTA_UNITS[name],
                "ranking": ranked,
                "linear": linear[name].tolist(),
                "exact": self.exact[name].tolist(),
                "difference": difference[name].tolist(),
                "linear_norm": float(np.linalg.norm(linear[name])),
                "exact_norm": float(np.linalg.norm(self.exact[name])),
            }
        return {
            "robot": self.robot,
            "units": dict(UNITS, orientation="deg"),
            "inputs": self.inputs.to_dict(),
            "errors": [{"name": e.name, "unit": e.unit, "value": float(v)} for e, v in zip(self.errors, self.values)],
            "quantities": quantities,
        }


def sensitivity_analysis(
    model: KinematicModel,
    inputs: Inputs,
    evaluator: Evaluator | None = None,
    sensitivity_evaluator: SensitivityEvaluator | None = None,
) -> SensitivityAnalysis:
    """Sensitivities at the configuration of ``inputs``, contributions of its
    errors, and the exact delta (one nominal and one real evaluation)."""
    evaluator = evaluator or Evaluator(model)
    sensitivity_evaluator = sensitivity_evaluator or SensitivityEvaluator(first_order_model(model), evaluator)
    rows = np.stack(
        [evaluator.argument_vector(inputs, with_errors=False), evaluator.argument_vector(inputs, with_errors=True)]
    )
    out = outputs_from_rows(evaluator.raw(rows))
    exact = deltas({k: v[:1] for k, v in out.items()}, {k: v[1:] for k, v in out.items()})
    S = sensitivity_evaluator.sensitivities(rows[0])
    return SensitivityAnalysis(
        robot=model.robot.name,
        inputs=inputs,
        errors=evaluator.errors,
        values=error_values(evaluator, inputs),
        sensitivity={name: S[name][0] for name in DELTA_QUANTITIES},
        exact={name: exact[name][0] for name in DELTA_QUANTITIES},
    )


__all__ = [
    "FirstOrderModel",
    "SensitivityAnalysis",
    "SensitivityEvaluator",
    "error_values",
    "first_order_model",
    "sensitivity_analysis",
]
