"""The recursive form's program builder: named assignments, step by step.

:class:`Program` collects the assignments ``name = expr`` of a recursive form
as the recursion is run on symbols (:func:`kinematic_program`, the forward
kinematic recursion link by link, with the per-link equations of
:mod:`kinerr.symbolic`), names the subexpressions shared within a step, then
:func:`finish` drops what the outputs do not need and :func:`count_operations`
counts what is left (:mod:`kinerr.display.operation_counts`). The names:
:mod:`kinerr.display.recursive`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import symengine as se

from kinerr.robot import to_symengine
from kinerr.symbolic import KinematicModel, LinkState, base_state, propagate
from kinerr.symbolic.cse import common_subexpressions

from .compact import component_indices
from .operation_counts import Operations, written_out_operations
from .recursive_document import Assignment

_XYZ = ("x", "y", "z")
#: A subexpression of one step is never too deep to stay in its expression.
_NO_DEPTH_LIMIT = 10**9


def _inline(x) -> bool:
    """A number, a symbol, or the negative of one: used as it is, never named."""
    if not x.args:
        return True
    return isinstance(x, se.Mul) and len(x.args) == 2 and x.args[0] == -1 and not x.args[1].args


class Program:
    """The assignments as they are made; names that clash with the model's get a ``_``."""

    def __init__(self, reserved: set):
        self.assignments: list[Assignment] = []
        self.reserved = set(reserved)
        self.counters: dict[str, int] = {}

    def define(self, name: str, expr, section: str):
        """``name = expr`` unless ``expr`` is a number or a (negated) symbol; the value to use."""
        expr = to_symengine(expr)
        if _inline(expr):
            return expr
        while name in self.reserved:
            name += "_"
        self.reserved.add(name)
        self.assignments.append(Assignment(name, expr, section))
        return se.Symbol(name)

    def vector(self, stem: str, exprs, section: str) -> se.Matrix:
        return se.Matrix(3, 1, [self.define(f"{stem}{c}", e, section) for c, e in zip(_XYZ, exprs)])

    def shared(self, exprs: list, prefix: str, section: str) -> list:
        """``exprs`` with the subexpressions used more than once named ``prefix<k>``."""
        replacements, reduced = common_subexpressions(exprs, prefix="_kinerr_step", max_depth=_NO_DEPTH_LIMIT)
        values = {}
        for symbol, definition in replacements:
            definition = definition.xreplace(values) if values else definition
            if _inline(definition):
                values[symbol] = definition
                continue
            k = self.counters.get(prefix, 0) + 1
            self.counters[prefix] = k
            values[symbol] = self.define(f"{prefix}{k}", definition, section)
        return [e.xreplace(values) if values else e for e in reduced]


def _trig_nodes(entries) -> list:
    """The ``sin`` and ``cos`` nodes of ``entries``, in the order first met."""
    seen, order = set(), []
    stack = list(reversed(list(entries)))
    while stack:
        x = stack.pop()
        if x in seen:
            continue
        seen.add(x)
        if isinstance(x, (se.sin, se.cos)):
            order.append(x)
            continue
        stack.extend(reversed(x.args))
    return order


def _location(program: Program, i: int, T: se.Matrix, angle, section: str) -> tuple[se.Matrix, se.Matrix]:
    """Named ``R(i-1,i)`` and ``r(i-1,i)`` of ``T = T(i-1,i)``: its sines and
    cosines first (``S<i>``, ``C<i>`` for the joint's ``angle``)."""
    entries = [T[a, b] for a in range(3) for b in range(4)]
    trig = {}
    others = {}
    for node in _trig_nodes(entries):
        arg = node.args[0]
        if angle is not None and arg == angle:
            tag = str(i)
        else:
            tag = others.setdefault(arg, f"{i}_{len(others) + 1}")
        letter = "S" if isinstance(node, se.sin) else "C"
        trig[node] = program.define(f"{letter}{tag}", node, section)
    entries = [e.xreplace(trig) for e in entries] if trig else entries
    entries = program.shared(entries, f"U{i}_", section)  # the real lengths used twice, ...
    R = se.Matrix(
        3, 3, [program.define(f"R{i}_{a + 1}{b + 1}", entries[4 * a + b], section) for a in range(3) for b in range(3)]
    )
    r = program.vector(f"r{i}", [entries[4 * a + 3] for a in range(3)], section)
    return R, r


def output_components(quantity: str, matrix: se.Matrix) -> list:
    return [
        (f"{quantity}_{index}" if index else quantity, e) for index, e in zip(component_indices(matrix.shape), matrix)
    ]


@dataclass
class KinematicProgram:
    R: list  # R[i] = named R(i-1,i), i = 1..n+1 (R[0] unused)
    r: list
    states: list  # named LinkState of {i}, i = 0..n+1
    R0: list  # named R(0,i)
    p0: list


def kinematic_program(program: Program, model: KinematicModel, gravity=None) -> KinematicProgram:
    robot, s = model.robot, model.symbols
    n = robot.n
    if gravity is None:
        gravity = s.g if model.gravity else None
    R_named, r_named, R0, p0 = [None], [None], [se.eye(3)], [se.zeros(3, 1)]
    states = [base_state(gravity)]
    for i in range(1, n + 2):
        section = f"link {i}" if i <= n else f"tool {{{i}}}"
        angle = s.q[i - 1] + s.dq[i - 1] if i <= n else None
        R, r = _location(program, i, model.T_parent[i - 1], angle, section)
        R_named.append(R)
        r_named.append(r)
        if i <= n:
            joint = robot.joints[i - 1]
            state = propagate(states[-1], R.T, r, joint.type, joint.axis, s.qd[i - 1], s.qdd[i - 1])
        else:
            state = propagate(states[-1], R.T, r)
        exprs = program.shared([*state.w, *state.v, *state.wd, *state.vd], f"U{i}_", section)
        states.append(
            LinkState(
                w=program.vector(f"w{i}", exprs[0:3], section),
                v=program.vector(f"v{i}", exprs[3:6], section),
                wd=program.vector(f"wd{i}", exprs[6:9], section),
                vd=program.vector(f"vd{i}", exprs[9:12], section),
            )
        )
        if i == 1:
            R0.append(R)
            p0.append(r)
            continue
        rot = R0[-1] * R
        pos = p0[-1] + R0[-1] * r
        exprs = program.shared([*rot, *pos], f"U{i}_", section)
        R0.append(
            se.Matrix(
                3,
                3,
                [
                    program.define(f"R0_{i}_{a + 1}{b + 1}", exprs[3 * a + b], section)
                    for a in range(3)
                    for b in range(3)
                ],
            )
        )
        p0.append(program.vector(f"p0_{i}", exprs[9:12], section))
    return KinematicProgram(R=R_named, r=r_named, states=states, R0=R0, p0=p0)


def reserved_symbols(model: KinematicModel) -> set:
    s = model.symbols
    return {str(x) for x in (*s.q, *s.dq, *s.qd, *s.qdd, *s.params, *s.dparams, s.g)}


def _used_only(assignments: list, outputs: dict) -> list:
    """The assignments the outputs need (the others dropped), in order."""
    needed = set()
    for rows in outputs.values():
        for _, e in rows:
            needed |= {str(x) for x in e.free_symbols}
    kept = []
    for a in reversed(assignments):
        if a.name in needed:
            kept.append(a)
            needed |= {str(x) for x in a.expr.free_symbols}
    return kept[::-1]


def finish(assignments: list, outputs: dict, reserved: set) -> tuple[list, dict]:
    """Drop what is not needed; an output that is a copy of a variable used
    nowhere else takes the variable's expression (one name fewer)."""
    assignments = _used_only(assignments, outputs)
    uses = {}
    for a in assignments:
        for x in a.expr.free_symbols:
            uses[str(x)] = uses.get(str(x), 0) + 1
    for rows in outputs.values():
        for _, e in rows:
            for x in e.free_symbols:
                uses[str(x)] = uses.get(str(x), 0) + 1
    by_name = {a.name: a for a in assignments}
    moved = set()
    for rows in outputs.values():
        for k, (label, e) in enumerate(rows):
            if isinstance(e, se.Symbol) and str(e) in by_name and uses[str(e)] == 1:
                rows[k] = (label, by_name[str(e)].expr)
                moved.add(str(e))
    return _renumbered([a for a in assignments if a.name not in moved], outputs, reserved)


_SHARED_NAME = re.compile(r"^(U\d+_)(\d+)$")


def _renumbered(assignments: list, outputs: dict, reserved: set) -> tuple[list, dict]:
    """The shared subexpressions ``U<i>_k`` of each step numbered 1, 2, ... again
    once the unused ones are gone (not where a new name is one of the model's
    own symbols, ``reserved``)."""
    counters, rename = {}, {}
    for a in assignments:
        match = _SHARED_NAME.match(a.name)
        if match:
            k = counters[match.group(1)] = counters.get(match.group(1), 0) + 1
            new = f"{match.group(1)}{k}"
            if new in reserved:
                return assignments, outputs
            if new != a.name:
                rename[se.Symbol(a.name)] = se.Symbol(new)
    if not rename:
        return assignments, outputs
    names = {str(old): str(new) for old, new in rename.items()}
    assignments = [Assignment(names.get(a.name, a.name), a.expr.xreplace(rename), a.section) for a in assignments]
    outputs = {q: [(label, e.xreplace(rename)) for label, e in rows] for q, rows in outputs.items()}
    return assignments, outputs


def count_operations(assignments: list, outputs: dict) -> Operations:
    total = Operations()
    for a in assignments:
        total = total + written_out_operations([a.expr])
    for rows in outputs.values():
        total = total + written_out_operations([e for _, e in rows])
    return total
