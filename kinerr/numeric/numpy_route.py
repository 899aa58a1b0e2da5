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

import numpy as np
import symengine as se

from kinerr.errors import KinerrError

from .cprint import real_number

#: NumPy's functions for SymEngine's (by class name).
_NUMPY_FUNCTIONS = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "asin": np.arcsin,
    "acos": np.arccos,
    "atan": np.arctan,
    "atan2": np.arctan2,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "tanh": np.tanh,
    "log": np.log,
    "Abs": np.abs,
}
#: Rows evaluated at once by :func:`numpy_function` are bounded so that its
#: live intermediates hold about this many numbers.
_BLOCK_NUMBERS = 1 << 22


def _constant(x) -> float:
    """An atom without symbols as a float (:func:`kinerr.numeric.cprint.real_number`)."""
    try:
        return real_number(x)
    except ValueError:
        raise KinerrError(f"cannot evaluate the model with NumPy: {x} is not a real number") from None


def _program(args, outputs):
    """The expression graph of ``outputs`` as a list of operations on
    registers, each distinct subexpression once (inputs before their users),
    and after each operation the registers no later operation reads."""
    index = {a: k for k, a in enumerate(args)}
    register = {}  # node -> register number
    constants = []  # (register, value)
    columns = []  # (register, column of the arguments)
    operations = []  # (kind, output register, input registers, extra)
    stack = [(e, False) for e in reversed(outputs)]
    while stack:
        x, done = stack.pop()
        if x in register:
            continue
        args_x = x.args
        if not done and args_x:
            stack.append((x, True))
            stack.extend((a, False) for a in reversed(args_x) if a not in register)
            continue
        k = len(register)
        register[x] = k
        if not args_x:
            if x in index:
                columns.append((k, index[x]))
            elif x.free_symbols:
                raise KinerrError(f"cannot evaluate the model: {x} is not among its arguments")
            else:
                constants.append((k, _constant(x)))
            continue
        inputs = [register[a] for a in args_x]
        if isinstance(x, se.Add):
            operations.append(("add", k, inputs, None))
        elif isinstance(x, se.Mul):
            operations.append(("mul", k, inputs, None))
        elif isinstance(x, se.Pow):
            operations.append(("pow", k, inputs, None))
        else:
            function = _NUMPY_FUNCTIONS.get(type(x).__name__)
            if function is None:
                raise KinerrError(f"cannot evaluate the model with NumPy: no function for {type(x).__name__}")
            operations.append(("call", k, inputs, function))
    last_read = {}
    for step, (_, _, inputs, _) in enumerate(operations):
        for r in inputs:
            last_read[r] = step
    keep = {register[e] for e in outputs}
    released = [[] for _ in operations]
    for r, step in last_read.items():
        if r not in keep:
            released[step].append(r)
    program = [
        (kind, k, inputs, extra, tuple(released[step])) for step, (kind, k, inputs, extra) in enumerate(operations)
    ]
    live = peak = len(columns) + len(constants)
    for _, _, _, _, gone in program:
        live += 1
        peak = max(peak, live)
        live -= len(gone)
    return len(register), peak, columns, constants, program, [register[e] for e in outputs]


def _run(program, n_registers, columns, constants, results, rows):
    values = [None] * n_registers
    for k, c in columns:
        values[k] = rows[:, c]
    for k, v in constants:
        values[k] = v
    for kind, k, inputs, extra, released in program:
        if kind == "add":
            acc = values[inputs[0]] + values[inputs[1]]
            for r in inputs[2:]:
                acc += values[r]
        elif kind == "mul":
            acc = values[inputs[0]] * values[inputs[1]]
            for r in inputs[2:]:
                acc *= values[r]
        elif kind == "pow":
            acc = np.power(values[inputs[0]], values[inputs[1]])
        else:
            acc = extra(*[values[r] for r in inputs])
        values[k] = acc
        for r in released:
            values[r] = None
    return [values[r] for r in results]


def numpy_function(args, outputs):
    """The NumPy route of evaluation, called like a SymEngine ``Lambdify`` on
    rows of arguments, shape ``(len(args),)`` or ``(N, len(args))``, with an
    optional ``out`` of shape ``(N, len(outputs))``.

    The expression graph is walked once (:func:`_program`): every distinct
    subexpression becomes one NumPy operation on whole columns of rows, so the
    preparation and the work per row are linear in the size of the graph; it
    serves models too large for SymEngine's ``cse`` and for LLVM (the table
    of routes of :class:`kinerr.numeric.Evaluator`). No code is generated.
    """
    n_registers, live, columns, constants, program, results = _program(list(args), list(outputs))
    block = max(16, _BLOCK_NUMBERS // max(live, 1))

    def call(arguments, out=None):
        rows = np.atleast_2d(np.asarray(arguments, dtype=float))
        if out is None:
            out = np.empty((rows.shape[0], len(results)))
        for start in range(0, rows.shape[0], block):
            stop = min(start + block, rows.shape[0])
            for k, column in enumerate(_run(program, n_registers, columns, constants, results, rows[start:stop])):
                out[start:stop, k] = column
        return out if np.ndim(arguments) == 2 else out[0]

    return call
