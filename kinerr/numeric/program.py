"""Straight-line programs: the model as a list of small definitions, their derivatives and their evaluation.

A derived model is a graph whose expressions, written out as trees, grow
exponentially with the number of joints; any walk that does not share nodes
(SymEngine's ``diff`` of a whole expression followed by ``subs``, its ``cse``,
its structural comparison after a hash collision, see
:mod:`kinerr.symbolic.cse`) then has a cliff in the number of joints. A
:class:`Program` holds the graph once, as statements ``t_k = definition``, each
definition a small expression in the inputs and earlier ``t``'s
(:func:`kinerr.symbolic.cse.common_subexpressions` makes it from the model's
outputs), so that everything after that works on small expressions only:

* :meth:`Program.derivatives` differentiates the program forward (the chain
  rule statement by statement: ``dt_k/dv_j = sum_s (d def_k / d s) ds/dv_j``
  over the symbols ``s`` of the definition, each partial a ``se.diff`` of one
  small definition, each new derivative one new statement), so the derivative
  program has at most (statements) x (variables) statements, and the big
  derivative graph is never built, hashed or substituted;
* :meth:`Program.gradients` gives the same by reverse differentiation (the
  adjoints of every output, statements last to first), with about
  (statements) x (outputs) statements: linear in the model for the 12 outputs
  of a tool pose or the 24 of the kinematics; :meth:`Program.differentiated`
  takes the smaller of the two;
* :meth:`Program.at` gives the program with some inputs fixed to numbers,
  statement by statement, and drops what no output reads (``derivatives`` and
  ``gradients`` do the same at zero in their own pass with ``at_zero``: the
  derivatives at zero errors of :mod:`kinerr.analysis.sensitivity`);
* :meth:`Program.numpy_function` evaluates it on NumPy columns: one NumPy
  operation per operation of a definition, in SymEngine's order of the
  arguments (as :func:`kinerr.numeric.cprint.c_expression`), on registers
  reused once their last reader has run (so blocks of many rows fit in
  memory), rows taken in blocks; no code is generated.

Every step is linear in the number of statements (times the outputs or the
variables for the derivatives). Measured (``tests/numeric/test_growth.py``,
random DH chains, dh errors, n = 6, 12, 25, 50): the operations of the
sensitivities 4,106, 11,115, 25,451, 52,662 and of the calibration Jacobian
2,257, 5,251, 11,765, 24,309. Arguments and outputs as the callers'
(internal units: rad, mm, s).
"""

from __future__ import annotations

import collections
import itertools
from collections.abc import Sequence

import numpy as np
import symengine as se

from kinerr.errors import KinerrError
from kinerr.robot import to_symengine
from kinerr.symbolic.cse import common_subexpressions

from .cprint import real_number

#: Names of the program's inputs and statements (not names a robot file can give: they start with ``_``).
INPUT_PREFIX = "_kinerr_in"
STATEMENT_PREFIX = "_kinerr_st"
#: Rows evaluated at once by :meth:`Program.numpy_function` are bounded so that its live registers
#: hold about this many numbers.
BLOCK_NUMBERS = 1 << 22
#: Models whose outputs have more distinct subexpressions than this (nodes of their graph,
#: :func:`kinerr.symbolic.cse.dag_size`) take the program route for their derivatives (sensitivities,
#: torque sensitivities): random DH chains of 12 joints have 1,438 for the kinematics, the built-in
#: robots at most 803 (the Franka Panda; its torques 1,112), so they keep SymEngine's route.
PROGRAM_NODES = 1200
#: NumPy's functions for SymEngine's (by class name), the set of :mod:`kinerr.numeric.cprint`.
_FUNCTIONS = {
    "sin": "sin",
    "cos": "cos",
    "tan": "tan",
    "asin": "arcsin",
    "acos": "arccos",
    "atan": "arctan",
    "atan2": "arctan2",
    "sinh": "sinh",
    "cosh": "cosh",
    "tanh": "tanh",
    "log": "log",
    "Abs": "abs",
}
_ZERO, _ONE = se.Integer(0), se.Integer(1)


def _is_leaf(x) -> bool:
    return x.is_Atom  # not ``x.args``: that builds the arguments' wrappers


def operation_count(expression) -> int:
    """Number of operations (nodes with arguments) of a small expression written as a tree."""
    count, stack = 0, [expression]
    while stack:
        x = stack.pop()
        args = x.args
        if args:
            count += 1
            stack.extend(args)
    return count


class Program:
    """A straight-line program: ``inputs`` (symbols), ``statements`` ``[(symbol, definition), ...]``
    (each definition in the inputs and earlier statements' symbols), ``outputs`` (expressions
    in the same symbols, usually a symbol or a number each).

    Made by :meth:`from_expressions`; :meth:`derivatives`, :meth:`at`, :meth:`with_outputs`
    give new programs (the statements are shared, never copied as expressions).

    Names. The statements a program adds to another's (:meth:`derivatives`, :meth:`gradients`,
    :meth:`atomic`) are named by the ``generation`` of the program they make and their place in it
    (``_kinerr_st<generation><tag><k>``), not by a counter of the process: the same program made
    twice, in one process or two, has the same names, so the same order of the terms in SymEngine's
    sums (which follows the symbols' hashes), the same numbers bit for bit and the same C source
    (:mod:`kinerr.numeric.program_kernel`, whose disk cache is keyed by the source). Names of
    different generations, or of the base program (``_kinerr_st<k>``), never meet."""

    def __init__(self, inputs: Sequence, statements: list, outputs: Sequence, free=None, generation: int = 0):
        self.inputs = list(inputs)
        self.statements = statements
        self.outputs = list(outputs)
        #: the free symbols of each statement's definition (by its symbol), shared by the programs made from
        #: this one (a program that adds statements writes into a map of its own in front of its base's:
        #: two programs made from one base may give the same name to different statements)
        self._free = {} if free is None else free
        #: 0 for a program of expressions, one more for each step that added statements
        self.generation = generation

    def _names(self, tag: str):
        """A function giving the names of the statements added to this program (see the class)."""
        counter = itertools.count()
        prefix = f"{STATEMENT_PREFIX}{self.generation + 1}{tag}"
        return lambda: se.Symbol(f"{prefix}{next(counter)}")

    def _added_free(self):
        """The map of free symbols of a program that adds statements to this one."""
        return collections.ChainMap({}, self._free)

    def _symbols(self, symbol, definition) -> set:
        """The free symbols of a statement's definition, computed once."""
        found = self._free.get(symbol)
        if found is None:
            found = self._free[symbol] = definition.free_symbols
        return found

    @classmethod
    def from_expressions(cls, args: Sequence, expressions: Sequence) -> Program:
        """The program of ``expressions`` (SymEngine) in the symbols ``args``: the inputs are renamed
        to private names (position ``k`` of ``args`` is input ``k``), the common subexpressions named
        (:func:`kinerr.symbolic.cse.common_subexpressions`, one walk of the graph).

        Raises
        ------
        KinerrError
            An expression has a symbol that is not among ``args``.
        """
        inputs = [se.Symbol(f"{INPUT_PREFIX}{k}") for k in range(len(args))]
        rename = dict(zip(args, inputs))

        def leaf(x):
            if isinstance(x, se.Symbol):
                if x not in rename:
                    raise KinerrError(f"cannot evaluate the model: {x} is not among its arguments")
                return rename[x]
            return x

        statements, outputs = common_subexpressions(list(expressions), prefix=STATEMENT_PREFIX, leaf=leaf)
        return cls(inputs, statements, outputs)

    @staticmethod
    def _named(statements: list, value, name):
        """``value`` itself if it is an atom, else a new statement's symbol (``name()``)."""
        if _is_leaf(value):
            return value
        symbol = name()
        statements.append((symbol, value))
        return symbol

    def differentiated(self, variables: Sequence[int], at_zero: bool = False) -> tuple[Program, list[list]]:
        """:meth:`gradients` (reverse) if the program has fewer outputs than ``variables``, else
        :meth:`derivatives` (forward): the smaller derivative program."""
        if len(self.outputs) < len(variables):
            return self.gradients(variables, at_zero)
        return self.derivatives(variables, at_zero)

    def with_outputs(self, outputs: Sequence) -> Program:
        """The same statements with other outputs (expressions in the program's symbols)."""
        return Program(self.inputs, self.statements, outputs, self._free, self.generation)

    def derivatives(self, variables: Sequence[int], at_zero: bool = False) -> tuple[Program, list[list]]:
        """Forward differentiation by the inputs of the positions ``variables``.

        With ``at_zero``, everything at ``variables = 0`` in the same pass (each definition and
        each partial derivative with the variables, and the statements that become numbers,
        substituted: as :meth:`at` of the result, without walking the derivative statements again).

        Returns
        -------
        tuple
            ``(program, jacobian)``. ``program``: these statements (at zero: those left) followed by those of the
            derivatives (its outputs are this program's, at zero with ``at_zero``);
            ``jacobian[k][j]``: the derivative of output ``k`` by input ``variables[j]``, an atom
            (a statement's symbol, an input or a number) of ``program``.

        Raises
        ------
        KinerrError
            A function SymEngine cannot differentiate.
        """
        if not all(_is_leaf(o) for o in self.outputs):
            return self.atomic().derivatives(variables, at_zero)
        written = _Written(self, variables, at_zero)
        statements, name = written.statements, self._names("d")
        grad: dict = {self.inputs[v]: {j: _ONE} for j, v in enumerate(variables)}
        for symbol, definition in self.statements:
            free = self._symbols(symbol, definition)
            written.copy(symbol, definition, free)
            dependent = [s for s in free if s in grad]
            if not dependent:
                continue
            terms: dict[int, list] = {}
            for s in sorted(dependent, key=str):
                partial = written.partial(definition, s)
                if partial == _ZERO:
                    continue
                partial = self._named(statements, partial, name)
                for j, d in grad[s].items():
                    terms.setdefault(j, []).append(_times(partial, d))
            grad[symbol] = {j: self._named(statements, _sum(t), name) for j, t in terms.items()}
        jacobian = []
        for output in self.outputs:
            g = grad.get(output, {})
            jacobian.append([g.get(j, _ZERO) for j in range(len(variables))])
        return written.program(self), jacobian

    def gradients(self, variables: Sequence[int], at_zero: bool = False) -> tuple[Program, list[list]]:
        """:meth:`derivatives` by reverse differentiation: the same result (to rounding), with a
        number of derivative statements about (statements) x (outputs) instead of (statements) x
        (variables), so linear in the program for a fixed number of outputs (the 12 of a tool
        pose, the 24 of the kinematics): the partial derivatives ``d def_u / d s`` of each
        definition once, then for every output the adjoints ``sum_u adj(u) d def_u / d s``,
        statements last to first."""
        if not all(_is_leaf(o) for o in self.outputs):
            return self.atomic().gradients(variables, at_zero)
        written = _Written(self, variables, at_zero)
        statements, name = written.statements, self._names("r")
        depends = {self.inputs[v] for v in variables}
        partials: dict = {}  # statement -> [(symbol s, d def / d s)], for the s that depend on the variables
        for symbol, definition in self.statements:
            free = self._symbols(symbol, definition)
            written.copy(symbol, definition, free)
            dependent = [s for s in free if s in depends]
            if not dependent:
                continue
            depends.add(symbol)
            row = []
            for s in sorted(dependent, key=str):
                partial = written.partial(definition, s)
                if partial != _ZERO:
                    row.append((s, self._named(statements, partial, name)))
            partials[symbol] = row
        # adjoints: contributions[s][k] collects adj_k(u) * d def_u / d s from the users u of s
        contributions: dict = {}
        for k, output in enumerate(self.outputs):
            if output in depends:
                contributions.setdefault(output, {}).setdefault(k, []).append(_ONE)
        for symbol, _ in reversed(self.statements):
            terms = contributions.pop(symbol, None)
            if terms is None:
                continue
            adjoint = {k: self._named(statements, _sum(t), name) for k, t in terms.items()}
            for s, partial in partials[symbol]:
                into = contributions.setdefault(s, {})
                for k, a in adjoint.items():
                    into.setdefault(k, []).append(_times(partial, a))
        jacobian = [[_ZERO] * len(variables) for _ in self.outputs]
        for j, v in enumerate(variables):
            for k, t in contributions.get(self.inputs[v], {}).items():
                jacobian[k][j] = self._named(statements, _sum(t), name)
        return written.program(self), jacobian

    def atomic(self) -> Program:
        """The same program with every output that is not an atom made a statement of its own."""
        statements, name = list(self.statements), self._names("a")
        outputs = [self._named(statements, o, name) for o in self.outputs]
        return Program(self.inputs, statements, outputs, self._added_free(), self.generation + 1)

    def at(self, values: dict) -> Program:
        """The program with the inputs of the positions in ``values`` fixed to those numbers
        (statement by statement: a definition that becomes an atom is substituted onward), and
        only the statements the outputs read."""
        known = {self.inputs[k]: _as_number(v) for k, v in values.items()}
        statements = []
        free_of: dict = {}
        for symbol, definition in self.statements:
            free = self._symbols(symbol, definition)
            hits = {s: known[s] for s in free if s in known}
            if not hits:
                statements.append((symbol, definition))
                free_of[symbol] = free
                continue
            new = definition.subs(hits)
            if _is_leaf(new):
                known[symbol] = new
            else:
                statements.append((symbol, new))
        outputs = []
        for output in self.outputs:
            hits = {s: known[s] for s in output.free_symbols if s in known}
            outputs.append(output.subs(hits) if hits else output)
        return Program(self.inputs, statements, outputs, free_of, self.generation).pruned()

    def pruned(self) -> Program:
        """Only the statements the outputs read (walked backwards once)."""
        needed = set()
        for output in self.outputs:
            needed |= output.free_symbols
        kept = []
        for symbol, definition in reversed(self.statements):
            if symbol in needed:
                kept.append((symbol, definition))
                needed |= self._symbols(symbol, definition)
        kept.reverse()
        return Program(self.inputs, kept, self.outputs, self._free, self.generation)

    def operations(self) -> int:
        """Number of operations of the program (of its definitions and outputs written out, each
        a small expression): what an evaluation computes."""
        return sum(operation_count(d) for _, d in self.statements) + sum(operation_count(o) for o in self.outputs)

    def _operations(self):
        """The program as operations on registers: ``(n_registers, columns, constants, operations,
        results)``; each operation ``(kind, register, input registers, extra)``, a register freed
        once its last reader has run is reused (so the registers live at once stay few)."""
        last: dict = {}
        for step, (symbol, definition) in enumerate(self.statements):
            for s in self._symbols(symbol, definition):
                last[s] = step
        for output in self.outputs:
            for s in output.free_symbols:
                last[s] = len(self.statements)
        count = [0]
        free: list[int] = []

        def new() -> int:
            if free:
                return free.pop()
            count[0] += 1
            return count[0] - 1

        register: dict = {}
        columns = []
        for k, s in enumerate(self.inputs):
            if s in last:
                register[s] = new()
                columns.append((register[s], k))
        constant_of: dict = {}
        constants = []
        operations = []

        number_register: dict = {}  # SymEngine number -> its register (read once per distinct number)

        def constant(value: float) -> int:
            key = repr(value)
            if key not in constant_of:  # a register of its own, never reused: set once, before the operations
                count[0] += 1
                constant_of[key] = count[0] - 1
                constants.append((constant_of[key], value))
            return constant_of[key]

        def emit(x) -> tuple[int, bool]:
            """The register of ``x`` and whether it is a scratch register of this definition."""
            args = x.args
            if not args:
                if isinstance(x, se.Symbol):
                    return register[x], False
                found = number_register.get(x)
                if found is None:
                    found = number_register[x] = constant(_value(x))
                return found, False
            if isinstance(x, se.Pow):
                base, exponent = args
                if base == se.E:
                    kind, extra, args = "call", np.exp, (exponent,)
                elif isinstance(exponent, se.Integer) and abs(int(exponent)) in (1, 2, 3):
                    k = int(exponent)
                    b, scratch = emit(base)
                    out = new()
                    operations.append(("mul" if abs(k) > 1 else "copy", out, [b] * abs(k), None))
                    if scratch:
                        free.append(b)
                    if k < 0:
                        operations.append(("inverse", out, [out], None))
                    return out, True
                elif exponent == se.Rational(1, 2):
                    kind, extra, args = "call", np.sqrt, (base,)
                elif exponent == se.Rational(-1, 2):
                    b, scratch = emit(base)
                    out = new()
                    operations.append(("call", out, [b], np.sqrt))
                    operations.append(("inverse", out, [out], None))
                    if scratch:
                        free.append(b)
                    return out, True
                else:
                    kind, extra = "call", np.power
            elif isinstance(x, se.Add):
                kind, extra = "add", None
            elif isinstance(x, se.Mul):
                kind, extra = "mul", None
            else:
                name = _FUNCTIONS.get(type(x).__name__)
                if name is None:
                    raise KinerrError(f"cannot evaluate the model with NumPy: no function for {type(x).__name__}")
                kind, extra = "call", getattr(np, name)
            operands = [emit(a) for a in args]
            out = new()
            operations.append((kind, out, [r for r, _ in operands], extra))
            free.extend(r for r, scratch in operands if scratch)
            return out, True

        inputs = set(self.inputs)
        for step, (symbol, definition) in enumerate(self.statements):
            if symbol not in last:  # read by nothing (pruned programs have none)
                continue
            r, scratch = emit(definition)
            if not scratch:  # an atom (not made by this module): a copy
                out = new()
                operations.append(("copy", out, [r], None))
                r = out
            register[symbol] = r
            for s in self._symbols(symbol, definition):  # registers whose last reader is this statement: reused
                if last[s] == step and s in register and s not in inputs:
                    free.append(register.pop(s))
        results = []
        for output in self.outputs:
            if output.free_symbols or output.args:
                r, _ = emit(output) if not isinstance(output, se.Symbol) else (register[output], False)
                results.append(r)
            else:
                results.append(constant(_value(output)))
        return count[0], columns, constants, operations, results

    def numpy_function(self):
        """The program evaluated on NumPy columns, called like a SymEngine ``Lambdify`` on rows of
        arguments, shape ``(len(inputs),)`` or ``(N, len(inputs))``, with an optional ``out`` of
        shape ``(N, len(outputs))``; rows are taken in blocks that keep the registers below
        :data:`BLOCK_NUMBERS` numbers. One NumPy operation per operation of a definition, in
        SymEngine's order of the arguments."""
        n_registers, columns, constants, operations, results = self._operations()
        n_inputs, n_outputs = len(self.inputs), len(self.outputs)
        # rows a block: the registers that hold arrays (not the input columns, views of the rows, nor
        # the constants, numbers) below BLOCK_NUMBERS numbers
        block = max(16, BLOCK_NUMBERS // max(n_registers - len(columns) - len(constants), 1))

        def run(rows, out):
            values = [None] * n_registers
            for k, c in columns:
                values[k] = rows[:, c]
            for k, v in constants:
                values[k] = v
            for kind, k, inputs, extra in operations:
                if kind == "add":
                    acc = values[inputs[0]] + values[inputs[1]]
                    for r in inputs[2:]:
                        acc += values[r]
                elif kind == "mul":
                    acc = values[inputs[0]] * values[inputs[1]]
                    for r in inputs[2:]:
                        acc *= values[r]
                elif kind == "call":
                    acc = extra(*[values[r] for r in inputs])
                elif kind == "inverse":
                    acc = 1.0 / values[inputs[0]]
                else:  # copy
                    acc = values[inputs[0]]
                values[k] = acc
            for j, r in enumerate(results):
                out[:, j] = values[r]

        def call(arguments, out=None):
            rows = np.atleast_2d(np.asarray(arguments, dtype=float))
            if rows.shape[1] != n_inputs:
                raise KinerrError(f"expected {n_inputs} arguments per row, got {rows.shape[1]}")
            if out is None:
                out = np.empty((rows.shape[0], n_outputs))
            for start in range(0, rows.shape[0], block):
                stop = min(start + block, rows.shape[0])
                run(rows[start:stop], out[start:stop])
            return out if np.ndim(arguments) == 2 else out[0]

        return call


class _Written:
    """The statements of a derivative program as :meth:`Program.derivatives` and
    :meth:`Program.gradients` write them (one pass over the program's statements): the program's
    own, or with ``at_zero`` each with the ``variables`` fixed at 0 (a statement that becomes a
    number or an atom is dropped and substituted where it is used), then those of the derivatives."""

    def __init__(self, program: Program, variables: Sequence[int], at_zero: bool):
        self.at_zero = at_zero
        self.known: dict = {program.inputs[v]: _ZERO for v in variables} if at_zero else {}
        self.free_of = {} if at_zero else program._added_free()
        self.statements: list = [] if at_zero else list(program.statements)

    def _fixed(self, x, free):
        hits = {s: self.known[s] for s in free if s in self.known}
        return x.subs(hits) if hits else x

    def copy(self, symbol, definition, free) -> None:
        """One statement of the program, at zero with ``at_zero`` (else already written)."""
        if not self.at_zero:
            return
        value = self._fixed(definition, free)
        if value is definition:
            self.statements.append((symbol, definition))
            self.free_of[symbol] = free
        elif _is_leaf(value):
            self.known[symbol] = value
        else:
            self.statements.append((symbol, value))

    def partial(self, definition, s):
        """``d definition / d s``, at zero with ``at_zero``."""
        partial = se.diff(definition, s)
        if isinstance(partial, (se.Derivative, se.Subs)):
            raise KinerrError(f"cannot differentiate {definition} in the model")
        return self._fixed(partial, partial.free_symbols) if self.at_zero else partial

    def program(self, program: Program) -> Program:
        """The written statements with ``program``'s outputs (at zero with ``at_zero``)."""
        outputs = [self.known.get(o, o) for o in program.outputs] if self.at_zero else program.outputs
        return Program(program.inputs, self.statements, outputs, self.free_of, program.generation + 1)


def _times(partial, factor):
    """``partial * factor`` of the chain rule, without a product by one."""
    if partial == _ONE:
        return factor
    return partial if factor == _ONE else partial * factor


def _sum(terms: list):
    """The sum of the chain rule's ``terms`` (the term itself if there is one)."""
    return terms[0] if len(terms) == 1 else se.Add(*terms)


def _as_number(v):
    if isinstance(v, se.Basic):
        return v
    v = float(v)
    return se.Integer(int(v)) if v.is_integer() else se.RealDouble(v)


def _value(x) -> float:
    try:
        return real_number(x)
    except ValueError:
        raise KinerrError(f"cannot evaluate the model with NumPy: {x} is not a real number") from None


def program_of(args: Sequence, expressions: Sequence) -> Program:
    """:meth:`Program.from_expressions` of ``expressions`` (SymPy or SymEngine) in ``args``."""
    return Program.from_expressions(list(args), [to_symengine(e) for e in expressions])


__all__ = ["PROGRAM_NODES", "Program", "operation_count", "program_of"]
