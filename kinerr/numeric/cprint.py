"""SymEngine expressions as numbers and as C99 text: the printer of the column kernel.

:func:`real_number` turns an atom without symbols into a correctly rounded
double; it is the one reading of SymEngine's numbers for every route that
turns the model into operations on doubles (the C kernel here, the NumPy
route of :func:`kinerr.numeric.evaluate.numpy_function`). :func:`c_number`
writes such a number as a C literal that reads back as the same double,
:func:`c_expression` one definition of a common-subexpression program as a C
expression, with the same operations in the same order as SymEngine's
arguments (no reassociation, so that the compiled numbers are those of the
expression).

Imports: SymEngine only (the lowest module of the compiled route).
"""

from __future__ import annotations

import math
from fractions import Fraction

import symengine as se

#: C function for each SymEngine function (by class name); the same set as
#: the Evaluator's NumPy route.
C_FUNCTIONS = {
    "sin": "sin",
    "cos": "cos",
    "tan": "tan",
    "asin": "asin",
    "acos": "acos",
    "atan": "atan",
    "atan2": "atan2",
    "sinh": "sinh",
    "cosh": "cosh",
    "tanh": "tanh",
    "log": "log",
    "Abs": "fabs",
}


#: Functions written as C expressions of their argument (``{a}``), where C has no function of
#: that meaning. ``sign``: ``np.sign``'s 1.0, -1.0, and 0.0 at 0 and -0.0, NaN at NaN (``a - a``,
#: 0.0 for every finite ``a``; NaN at +-inf too, where ``np.sign`` gives +-1); integer comparisons,
#: not ``?:``, so that GCC 12 still vectorizes a loop that also calls libmvec's ``sin`` (it
#: cannot if-convert a loop with control flow and vector calls).
C_FORMS = {"sign": "((double)(({a} > 0.0) - ({a} < 0.0)) + ({a} - {a}))"}


class NotCompilable(Exception):
    """The model or the platform cannot take the compiled route (a reason in words)."""


def real_number(x) -> float:
    """An atom without symbols (SymEngine integer, rational, float or constant
    such as ``pi``) as a float, rationals correctly rounded.

    Parameters
    ----------
    x : symengine.Basic
        A number: no free symbols, no arguments.

    Returns
    -------
    float
        The nearest double (``nan`` and ``inf`` as such).

    Raises
    ------
    ValueError
        ``x`` is not a real number (a complex number, an undefined value).

    >>> real_number(se.Rational(1, 3)) == 1 / 3, real_number(se.pi)
    (True, 3.141592653589793)
    """
    if isinstance(x, se.Integer):
        return float(int(x))
    if isinstance(x, se.Rational):
        numerator, denominator = x.get_num_den()
        return float(Fraction(int(numerator), int(denominator)))
    try:  # a float or a constant (pi, E); complex numbers do not convert
        return float(x)
    except (TypeError, ValueError, RuntimeError, OverflowError):
        raise ValueError(f"{x} is not a real number") from None


def c_number(x) -> str:
    """A SymEngine number as a C double literal, correctly rounded (negative
    values in parentheses, ``NAN``, ``INFINITY``).

    Raises
    ------
    NotCompilable
        ``x`` is not a real number.

    >>> c_number(se.Rational(-1, 4)), c_number(se.Integer(2))
    ('(-0.25)', '2.0')
    """
    try:
        value = real_number(x)
    except ValueError as exc:
        raise NotCompilable(str(exc)) from None
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    text = repr(value)
    return f"({text})" if value < 0 else text


def c_expression(x) -> str:
    """One definition of the program as C (its depth is bounded by the
    elimination, so the recursion is shallow); symbols are printed by name.

    Raises
    ------
    NotCompilable
        A function with no C form, or a number that is not real.

    >>> x, y = se.symbols("x y")
    >>> c_expression(se.sin(x) * y**2)
    '(kinerr_sq(y)*sin(x))'
    """
    args = x.args
    if not args:
        if isinstance(x, se.Symbol):
            return str(x)
        return c_number(x)
    if isinstance(x, se.Add):
        return "(" + " + ".join(c_expression(a) for a in args) + ")"
    if isinstance(x, se.Mul):
        return "(" + "*".join(c_expression(a) for a in args) + ")"
    if isinstance(x, se.Pow):
        return _c_power(*args)
    form = C_FORMS.get(type(x).__name__)
    if form is not None and len(args) == 1:
        return form.format(a=c_expression(args[0]))
    function = C_FUNCTIONS.get(type(x).__name__)
    if function is None:
        raise NotCompilable(f"no C function for {type(x).__name__}")
    return f"{function}(" + ", ".join(c_expression(a) for a in args) + ")"


def _c_power(base, exponent) -> str:
    """``base ** exponent`` as C: ``exp``, ``kinerr_sq``, ``kinerr_cube``, ``sqrt`` or ``pow``."""
    if base == se.E:
        return f"exp({c_expression(exponent)})"
    b = c_expression(base)
    if isinstance(exponent, se.Integer):
        k = int(exponent)
        power = {1: b, 2: f"kinerr_sq({b})", 3: f"kinerr_cube({b})"}.get(abs(k), f"pow({b}, {float(abs(k))!r})")
        return f"(1.0/{power})" if k < 0 else power
    if exponent == se.Rational(1, 2):
        return f"sqrt({b})"
    if exponent == se.Rational(-1, 2):
        return f"(1.0/sqrt({b}))"
    return f"pow({b}, {c_expression(exponent)})"
