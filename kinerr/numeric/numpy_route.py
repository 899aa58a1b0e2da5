"""The NumPy route of evaluation: the expression graph as NumPy operations on whole columns.

:func:`numpy_function` walks the graph of a model's outputs once and
evaluates every distinct subexpression as one NumPy operation on a block of
rows: no code is generated, and the preparation is linear in the size of the
graph. It serves models too large for SymEngine's ``cse`` and for LLVM, and
SymEngine builds without LLVM (when it is taken: the table of routes of
:class:`kinerr.numeric.Evaluator`). Arguments and outputs as the
Evaluator's (internal units: rad, mm, s).
"""

from __future__ import annotations

from .program import program_of


def numpy_function(args, outputs):
    """The NumPy route of evaluation, called like a SymEngine ``Lambdify`` on
    rows of arguments, shape ``(len(args),)`` or ``(N, len(args))``, with an
    optional ``out`` of shape ``(N, len(outputs))``.

    The expression graph is walked once into a straight-line program
    (:func:`kinerr.numeric.program.program_of`, its common subexpressions
    named) whose every operation is one NumPy operation on whole columns of
    rows (:meth:`kinerr.numeric.program.Program.numpy_function`), so the
    preparation and the work per row are linear in the size of the graph; it
    serves models too large for SymEngine's ``cse`` and for LLVM (the table
    of routes of :class:`kinerr.numeric.Evaluator`). No code is generated.

    Raises
    ------
    KinerrError
        A symbol that is not among ``args``, a function NumPy does not have,
        a number that is not real.
    """
    return program_of(list(args), list(outputs)).numpy_function()
