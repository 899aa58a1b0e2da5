"""Greedy factoring of polynomials with rational coefficients, for the σ-form.

A polynomial is a dict ``{monomial: Fraction}``, a monomial a tuple of
exponents. :class:`Factoring` pulls out, recursively, the monomial that saves
most multiplications (step 3 of :mod:`kinerr.display.compact`);
:func:`factored_operations` counts the operations of the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import gcd


def _content(poly: dict) -> Fraction:
    """Positive gcd of the coefficients, signed like the leading term."""
    numerators = 0
    denominators = 1
    for c in poly.values():
        numerators = gcd(numerators, c.numerator)
        denominators = denominators * c.denominator // gcd(denominators, c.denominator)
    lead = poly[max(poly)]
    value = Fraction(numerators, denominators)
    return value if lead > 0 else -value


def _gcd_monomial(monos) -> tuple:
    monos = list(monos)
    return tuple(min(m[j] for m in monos) for j in range(len(monos[0])))


def _divide(mono: tuple, by: tuple) -> tuple:
    return tuple(a - b for a, b in zip(mono, by))


def _key(poly: dict) -> frozenset:
    return frozenset(poly.items())


@dataclass
class Factoring:
    """Greedy factoring of primitive polynomials, memoized by polynomial."""

    n_vars: int

    def __post_init__(self):
        self.structure = {}  # key -> list of (Fraction, monomial, child key or None)

    def normalize(self, poly: dict) -> tuple[Fraction, tuple, dict]:
        """``poly = c * m * primitive`` with ``primitive``'s gcd monomial 1 and
        content 1 (leading coefficient positive)."""
        m = _gcd_monomial(poly)
        c = _content(poly)
        return c, m, {_divide(k, m): v / c for k, v in poly.items()}

    def factor(self, primitive: dict) -> frozenset:
        """Factor a primitive polynomial; returns its key (structure stored)."""
        key = _key(primitive)
        if key in self.structure:
            return key
        if len(primitive) == 1:
            self.structure[key] = [(c, m, None) for m, c in primitive.items()]
            return key
        best = None
        for v in range(self.n_vars):
            having = [m for m in primitive if m[v] > 0]
            if len(having) < 2:
                continue
            g = _gcd_monomial(having)
            saving = (len(having) - 1) * sum(g)
            rank = (saving, len(having), -v)
            if best is None or rank > best[0]:
                best = (rank, g, having)
        if best is None:
            self.structure[key] = [(c, m, None) for m, c in sorted(primitive.items())]
            return key
        _, g, having = best
        inner = {_divide(m, g): primitive[m] for m in having}
        rest = {m: c for m, c in primitive.items() if m not in having}
        items = [self._scaled_child(inner, g)]
        if rest:
            c, m, rest_primitive = self.normalize(rest)
            if c == 1 and sum(m) == 0 and len(rest_primitive) > 1:
                items.extend(self.structure[self.factor(rest_primitive)])  # flatten the sum
            else:
                items.append(self._scaled_child(rest, None))
        self.structure[key] = items
        return key

    def _scaled_child(self, poly: dict, outer) -> tuple:
        c, m, primitive = self.normalize(poly)
        if outer is not None:
            m = tuple(a + b for a, b in zip(m, outer))
        if len(primitive) == 1:
            ((pm, pc),) = primitive.items()
            return (c * pc, tuple(a + b for a, b in zip(m, pm)), None)
        return (c, m, self.factor(primitive))


def factored_operations(structure: dict, key, memo: dict) -> int:
    """Operation count of a factored polynomial (children counted fully)."""
    if key in memo:
        return memo[key]
    total = len(structure[key]) - 1
    for c, m, child in structure[key]:
        factors = sum(m) + (child is not None) + (abs(c) != 1)
        total += max(factors - 1, 0) + (factored_operations(structure, child, memo) if child is not None else 0)
    memo[key] = total
    return total
