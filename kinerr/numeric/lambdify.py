"""Compiling expressions with SymEngine's ``Lambdify``, safely named.

``Lambdify(args, outputs, cse=True)`` names its common subexpressions
``x0, x1, ...``; a model whose own symbols are called ``x1, x2, ...`` (every
robot imported from a URDF has parameters ``x<i>, y<i>, z<i>``) then computes
wrong numbers, silently (measured on the imported UR5's torques: -0.174
instead of -0.499). :func:`lambdify` renames the arguments first to
``kinerr_arg_0, kinerr_arg_1, ...``, names that cannot meet the compiler's
(LLVM takes only plain symbols, so SymEngine's dummies will not do).
"""

from __future__ import annotations

from collections.abc import Sequence

import symengine as se

from kinerr.symbolic.cse import substitute_together


def lambdify(args: Sequence[se.Symbol], outputs: Sequence[se.Basic], backend: str, cse: bool = True):
    """``se.Lambdify(args, outputs, backend=backend, cse=cse)`` with the
    arguments renamed (same positions, so the compiled function takes the same
    rows).

    >>> x1, x2 = se.symbols("x1 x2")
    >>> f = lambdify([x1, x2], [(x1 + x2) ** 2 + se.sin(x1 + x2) * x2], backend="lambda")
    >>> round(float(f([0.5, 1.5])[0]), 12) == round(4 + 1.5 * float(se.sin(2)), 12)
    True
    """
    dummies = [se.Symbol(f"kinerr_arg_{k}") for k in range(len(args))]
    # in one call, so that a subexpression shared by several outputs stays one object
    renamed = substitute_together(outputs, dict(zip(args, dummies)))
    return se.Lambdify(dummies, renamed, backend=backend, cse=cse)
