"""Operation counts of symbolic expressions, for the recursive form and the closed form.

Counts (:class:`Operations`): a sum of ``k`` terms is ``k - 1``
additions (subtractions included), a product of ``k`` factors ``k - 1``
multiplications, a numeric factor other than ``±1`` one more (a sign is free),
an integer power ``x^e`` is ``e - 1`` multiplications (a negative power one
more, the division), and ``sin``, ``cos``, ``sign`` are functions. The
recursive form's counts are those of its assignments and outputs, each counted
once. The closed form's counts are those of the full closed expressions
(``KinematicModel.frame0``, ``DynamicModel.tau``) **written out**: every
subexpression counted at each of its uses, as ``kinerr derive --full`` prints
them (computed on the expression graph, in time linear in its size).
"""

from __future__ import annotations

from dataclasses import dataclass

import symengine as se

from kinerr.robot import to_symengine


@dataclass(frozen=True)
class Operations:
    """Arithmetic operations of a set of expressions (the rules: module docstring)."""

    multiplications: int = 0
    additions: int = 0
    functions: int = 0

    def __add__(self, other: Operations) -> Operations:
        return Operations(
            self.multiplications + other.multiplications,
            self.additions + other.additions,
            self.functions + other.functions,
        )

    def to_text(self) -> str:
        return f"{self.multiplications:,} multiplications, {self.additions:,} additions, {self.functions:,} functions"

    def to_dict(self) -> dict:
        return {"multiplications": self.multiplications, "additions": self.additions, "functions": self.functions}


def _own_operations(x) -> tuple[int, int, int]:
    """(multiplications, additions, functions) of the node ``x`` alone."""
    if isinstance(x, se.Add):
        return 0, len(x.args) - 1, 0
    if isinstance(x, se.Mul):
        args = x.args
        signs = sum(1 for a in args if a.is_Number and abs(a) == 1)
        return len(args) - 1 - signs, 0, 0
    if isinstance(x, se.Pow):
        exponent = x.args[1]
        if exponent.is_Integer:
            e = int(exponent)
            return abs(e) - 1 + (e < 0), 0, 0
        return 0, 0, 1
    if isinstance(x, se.Function):
        return 0, 0, 1
    return 0, 0, 0


def written_out_operations(expressions) -> Operations:
    """Operations of ``expressions`` written out as trees (a shared subexpression
    counted at each use), computed on the graph in time linear in its size."""
    totals = {}
    stack = [(to_symengine(e), False) for e in expressions]
    while stack:
        x, done = stack.pop()
        if done:
            m, a, f = _own_operations(x)
            for child in x.args:
                cm, ca, cf = totals[child]
                m, a, f = m + cm, a + ca, f + cf
            totals[x] = (m, a, f)
            continue
        if x in totals:
            continue
        totals[x] = None  # on the stack
        stack.append((x, True))
        stack.extend((c, False) for c in x.args if c not in totals)
    out = Operations()
    for e in expressions:
        out = out + Operations(*totals[to_symengine(e)])
    return out
