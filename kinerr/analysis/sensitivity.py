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

The derivatives are symbolic and exact, taken at ``e = 0``
(:func:`derivatives_at_zero`: the chain rule applied once per node of the
model's expression graph, forward from the errors, so that the derivatives
share their subexpressions as the model does and the work grows with the
size of the graph times the number of errors, not with the size of the
expressions written out as trees); they are functions of ``q, qd, qdd`` and
the nominal parameters only. ``S_j e_j`` is the *contribution* of error ``j``.

Large models (more than :data:`kinerr.numeric.program.PROGRAM_NODES` distinct
subexpressions: chains of about 10 joints and more, no built-in robot) take the
program route (:func:`uses_program`, :func:`derivative_program`): the model's
common-subexpression program is differentiated statement by statement,
by reverse (adjoint) differentiation, at ``e = 0`` in the same pass (:mod:`kinerr.numeric.program`),
and evaluated by :func:`kinerr.numeric.program_kernel.program_function` (its compiled kernel once it
has paid, else NumPy columns), so that neither the derivative graph nor a
dictionary of its nodes is ever built (on such a graph SymEngine's hash
collisions make each lookup a tree walk, :mod:`kinerr.symbolic.cse`: 50 joints
did not finish in 200 s). The symbolic matrices of :class:`FirstOrderModel` are
then made only if asked for. Both routes give the same numbers to about 1e-15
relative.

Units: ``S_j`` is in the delta's unit (mm, deg, mm/s, deg/s, mm/s^2,
deg/s^2) per the error's interface unit (deg for a revolute joint error, mm
otherwise); inside, the derivatives are taken in radians and mm.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import symengine as se

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.numeric import (
    DELTA_QUANTITIES,
    DELTA_UNITS,
    LABELS,
    UNITS,
    Evaluator,
    Inputs,
    deltas,
    error_symbols,
    evaluator_of,
    lambdify,
    outputs_from_rows,
    vee,
)
from kinerr.numeric.evaluate import MAX_LLVM_DAG_SIZE, Vectorized, numpy_function
from kinerr.numeric.program import PROGRAM_NODES, Program
from kinerr.numeric.program_kernel import program_function
from kinerr.symbolic import QUANTITIES, KinematicModel
from kinerr.symbolic.cse import dag_size

_ANGULAR = ("omega", "omega_dot")


def _sum(terms: list):
    return terms[0] if len(terms) == 1 else se.Add(*terms)


def _partials(x, values: list) -> list:
    """``d f / d a_i`` of a function node ``x = f(a_1 .. a_k)`` at ``a = values``."""
    dummies = [se.Dummy(f"kinerr_a{i}") for i in range(len(values))]
    f = x.func(*dummies)
    at = dict(zip(dummies, values))
    out = []
    for z in dummies:
        d = se.diff(f, z).subs(at)
        if isinstance(d, (se.Derivative, se.Subs)):
            raise KinerrError(f"cannot differentiate {type(x).__name__} in the model")
        out.append(d)
    return out


def derivatives_at_zero(expressions, symbols) -> list[list]:
    """``J[k][j] = d expressions[k] / d symbols[j]`` at ``symbols = 0``, exactly.

    Forward-mode differentiation on the expression graph: each distinct node
    ``x`` is visited once (a dictionary keyed by the node, as in
    :mod:`kinerr.symbolic.cse`), giving its value at zero ``x_0`` and its
    derivatives ``dx/ds_j`` at zero for the symbols it depends on, from those
    of its arguments by the chain rule:

    .. math::

        d(\\textstyle\\sum a_i) = \\sum da_i, \\qquad
        d(\\textstyle\\prod a_i) = \\sum_i da_i \\prod_{k \\ne i} a_{k,0}, \\qquad
        d f(a) = \\sum_i \\partial_i f(a_0)\\, da_i

    (a power ``b^p`` is a function of ``b`` and ``p``). Nodes that depend on no
    symbol are not rebuilt; the results share their subexpressions.

    >>> x, y, e = se.symbols("x y e")
    >>> derivatives_at_zero([se.sin(x + e) * (y + e) ** 2, x * y], [e])
    [[2*y*sin(x) + y**2*cos(x)], [0]]
    """
    index = {s: j for j, s in enumerate(symbols)}
    one, zero = se.Integer(1), se.Integer(0)
    value, grad = {}, {}  # node -> node at zero; node -> {j: derivative at zero}, {} if constant in the symbols
    stack = [(e, False) for e in expressions]
    while stack:
        x, done = stack.pop()
        if x in value:
            continue
        args = x.args
        if not args:
            j = index.get(x)
            value[x], grad[x] = (x, {}) if j is None else (zero, {j: one})
            continue
        if not done:
            stack.append((x, True))
            stack.extend((a, False) for a in args if a not in value)
            continue
        grads = [grad[a] for a in args]
        if not any(grads):
            value[x], grad[x] = x, {}
            continue
        values = [value[a] for a in args]
        value[x] = x.func(*values)
        terms: dict[int, list] = {}
        if isinstance(x, se.Add):
            factors = [one] * len(args)
        elif isinstance(x, se.Mul):
            factors = [se.Mul(*(v for k, v in enumerate(values) if k != i)) if g else None for i, g in enumerate(grads)]
        else:
            factors = _partials(x, values)
        for g, factor in zip(grads, factors):
            for j, d in g.items():
                terms.setdefault(j, []).append(d if factor == one else factor * d)
        grad[x] = {j: _sum(t) for j, t in terms.items()}
    return [[grad[e].get(j, zero) for j in range(len(symbols))] for e in expressions]


@dataclass(frozen=True)
class FirstOrderModel:
    """Symbolic derivatives of the base-frame quantities at zero errors.

    Attributes
    ----------
    model : KinematicModel
    errors : tuple of ErrorSymbol
        The errors, in the order of ``model.symbols.errors``.
    jacobian : mapping of str to symengine.Matrix
        For each name of :data:`kinerr.symbolic.model.QUANTITIES`, the matrix
        ``d f / d e`` at ``e = 0`` in internal units (rad, mm): one row per
        component (3, or 9 for ``rotation``, row by row), one column per error.
        Computed on first use (:func:`derivatives_at_zero`): the numbers of
        :class:`SensitivityEvaluator` for a large model do not need it (they
        come from the model's program, :func:`derivative_program`).
    """

    model: KinematicModel
    errors: tuple
    jacobian: Mapping


class _LazyJacobian(Mapping):
    """The ``jacobian`` of :class:`FirstOrderModel`, computed on first access."""

    def __init__(self, model, errors):
        self._model, self._errors, self._value = model, errors, None

    def _get(self) -> dict:
        if self._value is None:
            components = {name: list(self._model.frame0[name]) for name in QUANTITIES}
            flat = [f for c in components.values() for f in c]
            rows = iter(derivatives_at_zero(flat, [e.symbol for e in self._errors]))
            m = len(self._errors)
            self._value = {
                name: se.Matrix(len(c), m, [d for _ in c for d in next(rows)]) for name, c in components.items()
            }
        return self._value

    def __getitem__(self, name):
        return self._get()[name]

    def __iter__(self):
        return iter(QUANTITIES)

    def __len__(self) -> int:
        return len(QUANTITIES)


def first_order_model(model: KinematicModel) -> FirstOrderModel:
    """Differentiate every base-frame expression of ``model`` by every error, at zero errors
    (the symbolic matrices on first use of ``jacobian``).

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic.model import derive_model
    >>> fo = first_order_model(derive_model(load_robot("fanuc-lr-mate-100ib")))
    >>> fo.jacobian["v"].shape, fo.jacobian["rotation"].shape
    ((3, 10), (9, 10))
    """
    errors = error_symbols(model)
    return FirstOrderModel(model=model, errors=errors, jacobian=_LazyJacobian(model, errors))


def derivative_program(args, expressions, variables, at_zero: bool = True) -> Program:
    """The program of ``expressions`` (in the symbols ``args``) and of their derivatives by the
    arguments of the positions ``variables``
    (:meth:`kinerr.numeric.program.Program.differentiated`: reverse for fewer outputs than
    variables, else forward, on the common-subexpression program: time and size linear in the
    model's program times the outputs or the variables), its outputs the derivatives row by row
    (``d expressions[k] / d args[variables[j]]`` at ``k * len(variables) + j``), at
    ``args[variables] = 0`` if ``at_zero``.

    >>> x, e = se.symbols("x e")
    >>> f = derivative_program([x, e], [se.sin(x + e) * (x + e)], [1]).numpy_function()
    >>> round(float(f([0.5, 0.0])[0]), 12) == round(float(se.cos(0.5) * 0.5 + se.sin(0.5)), 12)
    True
    """
    program = Program.from_expressions(list(args), list(expressions))
    derivatives, jacobian = program.differentiated(list(variables), at_zero=at_zero)
    return derivatives.with_outputs([d for row in jacobian for d in row]).pruned()


def uses_program(expressions) -> bool:
    """Whether derivatives of ``expressions`` take the program route (:func:`derivative_program`):
    more than :data:`kinerr.numeric.program.PROGRAM_NODES` distinct subexpressions (chains of
    about 10 joints and more; no built-in robot), where differentiating the graph and compiling
    its derivatives whole grows much faster than the model."""
    return dag_size(expressions, cap=PROGRAM_NODES + 1) > PROGRAM_NODES


def compile_derivatives(evaluator: Evaluator, outputs: list):
    """``outputs`` (derivatives in the symbols of ``evaluator.args``) compiled
    over the evaluator's argument rows, by the rule of :class:`kinerr.numeric.Evaluator`:
    its route, except that derivatives with more than
    :data:`kinerr.numeric.evaluate.MAX_LLVM_DAG_SIZE` distinct subexpressions
    take the NumPy route, linear in their size (SymEngine's ``cse`` and LLVM
    grow faster: 7 s of CPU for the 18,600 nodes of a 20-joint chain's derivatives);
    on the Evaluator's default route, calls of many rows take the column
    kernel (:class:`kinerr.numeric.evaluate.Vectorized`)."""
    large = dag_size(outputs, cap=MAX_LLVM_DAG_SIZE + 1) > MAX_LLVM_DAG_SIZE
    if large or evaluator.backend == "numpy":
        small = numpy_function(evaluator.args, outputs)
    else:
        small = lambdify(
            evaluator.args, outputs, backend="llvm" if evaluator.backend == "columns" else evaluator.backend
        )
    if getattr(evaluator, "vectorized", False):  # calls of many rows: the column kernel
        return Vectorized(evaluator.args, outputs, small)
    return small


def range_of(columns: slice) -> range:
    """The positions of a slice of argument columns."""
    return range(columns.start, columns.stop)


class SensitivityEvaluator:
    """Numbers from a :class:`FirstOrderModel`, for batches of configurations.

    The derivatives are compiled once over the same argument rows as
    ``evaluator`` (:func:`compile_derivatives`: SymEngine's LLVM ``Lambdify``,
    or the NumPy route of :func:`kinerr.numeric.evaluate.numpy_function` for
    large models; common subexpressions shared), so the rows built by
    ``Evaluator.arguments`` serve both; the error columns of those rows are
    ignored (the derivatives are taken at ``e = 0``).
    """

    def __init__(self, first_order: FirstOrderModel, evaluator: Evaluator):
        self.first_order = first_order
        self.evaluator = evaluator
        self.errors = first_order.errors
        model = first_order.model
        flat = [f for name in QUANTITIES for f in model.frame0[name]]
        if uses_program(flat):  # a large model: derivatives of its program (kernel or NumPy columns)
            self._function = program_function(
                derivative_program(evaluator.args, flat, range_of(evaluator.error_columns))
            )
        else:
            outputs = []
            for name in QUANTITIES:
                outputs.extend(first_order.jacobian[name])  # row by row
            self._function = compile_derivatives(evaluator, outputs)
        self._to_internal = np.array([e.to_internal for e in self.errors])

    def sensitivities(self, arguments: np.ndarray) -> dict:
        """``S`` for each row of ``arguments``, interface units.

        Parameters
        ----------
        arguments : numpy.ndarray
            Argument rows of the evaluator, shape ``(N, len(evaluator.args))``,
            or one row (the error columns are not used).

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
    """The errors of ``inputs`` in the order of ``evaluator.errors``, interface units, shape (m,)
    (:meth:`kinerr.numeric.Evaluator.error_values`)."""
    return evaluator.error_values(inputs)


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

    def _repr_html_(self) -> str:
        """Jupyter: per delta quantity, the errors ranked by ``|S_j e_j|`` (largest
        first): ``S_j e_j`` in the quantity's unit and ``|S_j|`` per unit of the
        error; then the linear prediction, the exact delta = nominal - real and
        their difference (the table of ``kinerr sensitivity``)."""
        contributions, linear, difference = self.contributions, self.linear, self.difference
        tables = []
        for name in DELTA_QUANTITIES:
            unit = DELTA_UNITS[name]
            rows = []
            for rank, j in enumerate(self.ranking(name), start=1):
                e, c = self.errors[j], contributions[name][:, j]
                size, per_unit = np.linalg.norm(c), np.linalg.norm(self.sensitivity[name][:, j])
                rows.append([rank, e.name, float(self.values[j]), e.unit, *map(float, c), float(size)])
                rows[-1] += [float(per_unit), f"{unit} per {e.unit}"]
            for label, vec in (
                ("linear prediction", linear[name]),
                ("exact delta", self.exact[name]),
                ("exact - linear", difference[name]),
            ):
                rows.append([None, label, None, "", *map(float, vec), float(np.linalg.norm(vec)), None, ""])
            header = ["rank", "error", "value", "unit", "x", "y", "z", "|S_j e_j|", "|S_j|", "unit of S_j"]
            tables.append(
                _html.table(
                    header,
                    rows,
                    units=["", "", "", "", unit, unit, unit, unit, "", ""],
                    caption=f"{LABELS[name]} ({unit}): contributions S_j e_j, largest first",
                )
            )
        return _html.block(
            f"{self.robot}: first-order error model, end effector in frame {{0}}",
            _html.configuration(self.inputs.q, self.inputs.qd, self.inputs.qdd),
            *tables,
            notes=[
                "delta = nominal - real ~ sum_j S_j e_j, S_j = d(delta)/d(e_j) at e = 0",
                "orientation: rotation vector theta of R_nominal R_real^T = exp([theta]x), deg",
            ],
        )


def sensitivity_analysis(
    model: KinematicModel,
    inputs: Inputs,
    evaluator: Evaluator | None = None,
    sensitivity_evaluator: SensitivityEvaluator | None = None,
) -> SensitivityAnalysis:
    """Sensitivities at the configuration of ``inputs``, contributions of its
    errors, and the exact delta (one nominal and one real evaluation).

    Parameters
    ----------
    model : KinematicModel
    inputs : Inputs
        The configuration (``q`` deg or mm, ``qd`` per s, ``qdd`` per s^2), the
        parameters (mm), the errors (deg or mm) and ``g`` (mm/s^2) where the
        model has gravity.
    evaluator, sensitivity_evaluator : optional
        Made from ``model`` when not given (to reuse their compiled code).

    Returns
    -------
    SensitivityAnalysis
        ``S`` of every delta quantity (frame ``{0}``, shape (3, m), per deg or
        per mm of each error), the error values of ``inputs`` (deg or mm) and
        the exact ``delta = nominal - real`` (units of
        :mod:`kinerr.numeric.deltas`); its ``contributions`` are ``S_j e_j``.

    Raises
    ------
    kinerr.errors.KinerrError
        Not raised here: ``inputs`` are checked where they are made
        (:mod:`kinerr.numeric.inputs`: unknown names, wrong lengths, numbers
        out of range).
    """
    evaluator = evaluator or evaluator_of(model)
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
    "compile_derivatives",
    "derivative_program",
    "derivatives_at_zero",
    "error_values",
    "first_order_model",
    "sensitivity_analysis",
]
