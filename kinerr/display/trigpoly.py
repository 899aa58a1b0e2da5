"""Trigonometric polynomials: an exact canonical form for kinerr's expressions.

Every expression of a kinerr model is a polynomial in some symbols (lengths,
joint velocities, ...) and in ``sin`` and ``cos`` of integer combinations of
angle symbols. Writing ``cos(phi) = (e^{i phi} + e^{-i phi})/2`` and
``sin(phi) = (e^{i phi} - e^{-i phi})/(2i)`` turns it into a sum of terms

.. math:: c \\; x^{a} \\; e^{i\\, k \\cdot \\theta}

with a Gaussian-rational coefficient ``c``, a monomial ``x^a`` in the other
symbols and an integer *phase* vector ``k`` over the angles ``theta``. This
(Fourier) form is unique: two expressions are equal exactly when their forms
are. A change of angle variables ``psi = A theta`` (``A`` unimodular) acts on
the phases alone, ``k -> A^{-T} k``, which makes it cheap to search for the
angle sums in which an expression is shortest (:func:`choose_angle_basis`).

:func:`product_form` turns the Fourier form back into an ordinary polynomial
in ``cos(psi_j)`` and ``sin(psi_j)`` of the new angles, the unique one of
degree at most 1 in each ``sin`` (``cos(m psi) = T_m(cos psi)``,
``sin(m psi) = sin(psi) U_{m-1}(cos psi)``, Chebyshev polynomials).

Everything here is exact rational arithmetic on plain dictionaries; SymPy is
used only to read expressions in.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from fractions import Fraction
from math import gcd

import numpy as np
import sympy

#: A Gaussian rational ``re + i im`` as a pair of Fractions.
_ZERO = (Fraction(0), Fraction(0))


@dataclass(frozen=True)
class TrigVariables:
    """The variables of a set of trigonometric polynomials.

    Attributes
    ----------
    gens : tuple of sympy.Expr
        Non-trigonometric generators (symbols, or opaque factors such as
        ``sqrt(2)``), in a deterministic order.
    angles : tuple of sympy.Symbol
        The symbols that appear inside ``sin`` and ``cos``.
    """

    gens: tuple
    angles: tuple


def _phase_of(argument, angle_index: dict) -> tuple | None:
    """Integer phase vector of a trig argument, or None if it is not an
    integer combination of symbols without a constant term."""
    coefficients = sympy.Add.make_args(sympy.expand(argument))
    phase = [0] * len(angle_index)
    for term in coefficients:
        coeff, rest = term.as_coeff_Mul()
        if not (isinstance(rest, sympy.Symbol) and coeff.is_Integer and rest in angle_index):
            return None
        phase[angle_index[rest]] += int(coeff)
    return tuple(phase)


def _trig_atoms(expressions) -> list:
    atoms = set()
    for e in expressions:
        atoms |= e.atoms(sympy.sin, sympy.cos)
    return sorted(atoms, key=sympy.default_sort_key)


#: At most this many Fourier terms are formed from the expanded terms
#: (``sum over terms of 2^(trig degree)``); angles beyond the budget stay opaque.
SPECTRUM_BUDGET = 1_000_000
#: Angles that are not ``preferred`` (small error angles, say) get this share
#: of the budget; outside it they are opaque, with ``sin^2 = 1 - cos^2`` only.
OTHER_ANGLES_SHARE = 20


def _spectrum_size(trig: list, angles: frozenset) -> int:
    """Estimated number of Fourier terms of one product of trig factors."""
    powers = defaultdict(int)
    for symbols, p in trig:
        if symbols <= angles:
            for a in symbols:
                powers[a] += p
    size = 1
    for p in powers.values():
        size *= 1 + p
    return size


def trig_variables(expressions, preferred=(), budget: int = SPECTRUM_BUDGET) -> TrigVariables:
    """The angles and the other generators of *expanded* SymPy expressions.

    Angles are the symbols inside ``sin``/``cos`` arguments that are integer
    combinations of symbols; they are taken in the order ``preferred`` first,
    each while the estimated Fourier form stays within ``budget`` terms, then
    the others sorted, within ``budget / OTHER_ANGLES_SHARE``. A ``sin``/``cos`` of anything else is an opaque generator
    (still exact, just not combined).
    """
    atoms = _trig_atoms(expressions)
    candidates = set()
    for atom in atoms:
        candidates |= atom.args[0].free_symbols
    everything = {a: k for k, a in enumerate(sorted(candidates, key=sympy.default_sort_key))}
    valid = {
        atom: frozenset(atom.args[0].free_symbols) for atom in atoms if _phase_of(atom.args[0], everything) is not None
    }
    terms = []  # per term: [(symbols of the trig factor, power)]; cost: prod over angles of (1 + power)
    for e in expressions:
        for term in sympy.Add.make_args(e):
            trig = []
            for factor in sympy.Mul.make_args(term):
                base, exp = factor.as_base_exp()
                if base in valid and exp.is_Integer and exp > 0:
                    trig.append((valid[base], int(exp)))
            if trig:
                terms.append(trig)
    first = [a for a in preferred if a in candidates]
    others = [a for a in sorted(candidates, key=sympy.default_sort_key) if a not in first]
    chosen = []
    for a, limit in [(a, budget) for a in first] + [(a, budget // OTHER_ANGLES_SHARE) for a in others]:
        trial = frozenset([*chosen, a])
        cost = sum(_spectrum_size(trig, trial) for trig in terms)
        if cost <= limit:
            chosen.append(a)
    angles = tuple(chosen)
    angle_index = {a: k for k, a in enumerate(angles)}
    gens = set()
    for e in expressions:
        for term in sympy.Add.make_args(e):
            for factor in sympy.Mul.make_args(term):
                if factor.is_Number:
                    continue
                base, exp = factor.as_base_exp()
                if (
                    isinstance(base, (sympy.sin, sympy.cos))
                    and exp.is_Integer
                    and exp > 0
                    and _phase_of(base.args[0], angle_index) is not None
                ):
                    continue
                if exp.is_Integer and exp > 0:
                    gens.add(base)
                else:
                    gens.add(factor)
    return TrigVariables(gens=tuple(sorted(gens, key=sympy.default_sort_key)), angles=angles)


def _spectrum_product(a: dict, b: dict) -> dict:
    new = defaultdict(lambda: (0, 0))
    for k, (x, y) in a.items():
        for k2, (u, w) in b.items():
            re, im = new[k + k2]
            new[k + k2] = (re + x * u - y * w, im + x * w + y * u)
    return {k: c for k, c in new.items() if c != (0, 0)}


def _cos_sin_spectrum(a: int, b: int) -> dict:
    """``cos(x)^a sin(x)^b`` as ``{k: (re, im)}``: integer Gaussian coefficients
    of ``e^{i k x}`` over the common denominator ``2^(a+b)``."""
    spectrum = {0: (1, 0)}
    for _ in range(a):
        spectrum = _spectrum_product(spectrum, {1: (1, 0), -1: (1, 0)})
    for _ in range(b):
        spectrum = _spectrum_product(spectrum, {1: (0, -1), -1: (0, 1)})
    return spectrum


def _atom_polynomial(kind: type, phase: tuple) -> dict:
    """``cos(k.theta)`` or ``sin(k.theta)`` as an integer polynomial
    ``{(cos exponents..., sin exponents...): coefficient}`` in the single angles:
    the real or imaginary part of ``prod_j (cos t_j + i sin t_j)^{k_j}``."""
    n = len(phase)
    poly = {(0,) * (2 * n): (1, 0)}
    for j, k in enumerate(phase):
        sign = 1 if k > 0 else -1
        for _ in range(abs(k)):
            new = defaultdict(lambda: (0, 0))
            for e, (x, y) in poly.items():
                for extra, (u, w) in ((j, (1, 0)), (n + j, (0, sign))):
                    key = list(e)
                    key[extra] += 1
                    key = tuple(key)
                    re, im = new[key]
                    new[key] = (re + x * u - y * w, im + x * w + y * u)
            poly = {e: c for e, c in new.items() if c != (0, 0)}
    part = 0 if kind is sympy.cos else 1
    return {e: c[part] for e, c in poly.items() if c[part]}


def _poly_product(a: dict, b: dict) -> dict:
    out = defaultdict(int)
    for e, x in a.items():
        for f, y in b.items():
            out[tuple(i + j for i, j in zip(e, f))] += x * y
    return {e: c for e, c in out.items() if c}


class SpectrumTooLarge(ValueError):
    """A Fourier form (:func:`fourier_form`) would have more terms than allowed."""


def fourier_form(expression, variables: TrigVariables, max_terms: int | None = None) -> dict:
    """The Fourier form ``{(monomial, phase): coefficient}`` of an *expanded*
    SymPy polynomial in ``variables``; ``monomial`` is an exponent tuple over
    ``variables.gens``, ``phase`` an integer tuple over ``variables.angles``,
    ``coefficient`` a Gaussian rational ``(re, im)`` of Fractions.

    The terms are first collected as products of powers of ``cos`` and ``sin``
    of single angles, then converted one angle at a time,
    ``cos^a sin^b = 2^-(a+b) (e^{ix} + e^{-ix})^a (-i)^b (e^{ix} - e^{-ix})^b``,
    merging equal terms after each angle (exact integer arithmetic over one
    common denominator ``L 2^D``).

    With ``max_terms``, :class:`SpectrumTooLarge` is raised as soon as the
    terms collected, or those after an angle is converted, are more: the work
    stays in proportion to ``max_terms`` (times the largest power of a cos or sin)."""
    gen_index = {g: k for k, g in enumerate(variables.gens)}
    angle_index = {a: k for k, a in enumerate(variables.angles)}
    n = len(variables.angles)
    unit = {}  # trig atom -> its exponent slot, or its polynomial in single angles
    products = defaultdict(Fraction)  # (monomial, cos/sin exponents) -> coefficient
    for term in sympy.Add.make_args(expression):
        if term == 0:
            continue
        coeff, factors = term.as_coeff_mul()
        mono = [0] * len(variables.gens)
        trig = {(0,) * (2 * n): 1}
        for factor in factors:
            base, exp = factor.as_base_exp()
            slot = None
            if isinstance(base, (sympy.sin, sympy.cos)) and exp.is_Integer and exp > 0:
                if base not in unit:
                    phase = _phase_of(base.args[0], angle_index)
                    if phase is None:
                        unit[base] = None
                    elif sum(abs(k) for k in phase) == 1 and max(phase) == 1:
                        j = phase.index(1)
                        unit[base] = j if isinstance(base, sympy.cos) else n + j
                    else:
                        unit[base] = _atom_polynomial(type(base), phase)
                slot = unit[base]
            if slot is None:
                if exp.is_Integer and exp > 0:
                    mono[gen_index[base]] += int(exp)
                else:
                    mono[gen_index[factor]] += 1
            elif isinstance(slot, int):
                trig = {tuple(x + (int(exp) if i == slot else 0) for i, x in enumerate(e)): c for e, c in trig.items()}
            else:
                for _ in range(int(exp)):
                    trig = _poly_product(trig, slot)
        mono = tuple(mono)
        value = Fraction(int(sympy.numer(coeff)), int(sympy.denom(coeff)))
        for e, c in trig.items():
            products[(mono, e)] += value * c
    products = {k: c for k, c in products.items() if c}
    if not products:
        return {}
    if max_terms is not None and len(products) > max_terms:
        raise SpectrumTooLarge(f"more than {max_terms:,} Fourier terms")
    common = 1
    for c in products.values():
        common = common * c.denominator // gcd(common, c.denominator)
    degree = max(sum(e) for _, e in products)
    scale = common << degree
    zero_phase = (0,) * n
    state = {(mono, e, zero_phase): (int(c * scale), 0) for (mono, e), c in products.items()}
    spectra = {}
    for j in range(n):
        new = defaultdict(lambda: (0, 0))
        for (mono, e, phase), (x, y) in state.items():
            a, b = e[j], e[n + j]
            if a + b == 0:
                re, im = new[(mono, e, phase)]
                new[(mono, e, phase)] = (re + x, im + y)
                continue
            if (a, b) not in spectra:
                spectra[(a, b)] = _cos_sin_spectrum(a, b)
            x, y = x >> (a + b), y >> (a + b)  # exact: see the docstring
            rest = list(e)
            rest[j] = rest[n + j] = 0
            rest = tuple(rest)
            for k, (u, w) in spectra[(a, b)].items():
                key = (mono, rest, (*phase[:j], k, *phase[j + 1 :]))
                re, im = new[key]
                new[key] = (re + x * u - y * w, im + x * w + y * u)
        state = {key: c for key, c in new.items() if c != (0, 0)}
        if max_terms is not None and len(state) > max_terms:
            raise SpectrumTooLarge(f"more than {max_terms:,} Fourier terms")
    return {(mono, phase): (Fraction(x, scale), Fraction(y, scale)) for (mono, _, phase), (x, y) in state.items()}


def choose_angle_basis(forms, n_angles: int, max_moves: int = 64) -> tuple:
    """Integer matrix ``A`` (rows: new angles ``psi = A theta``) chosen
    greedily so that the phases of ``forms`` have the smallest total L1 norm.

    Each move replaces one new angle ``psi_b`` by ``psi_b +/- psi_a`` (a
    unimodular step; the phases change as ``m_a -> m_a -/+ m_b``), taken while
    it strictly lowers the cost; ties go to the first move in index order, so
    the result is deterministic. For parallel revolute joints this finds the
    angle sums: ``cos(t2)cos(t3) - sin(t2)sin(t3)`` has the phases
    ``+-(1, 1)`` and becomes ``cos(psi)`` with ``psi = t2 + t3``.
    """
    counts = defaultdict(int)
    for form in forms:
        for _, m in form:
            counts[m] += 1
    A = [[int(r == c) for c in range(n_angles)] for r in range(n_angles)]
    if not counts or n_angles < 2:
        return tuple(tuple(row) for row in A)
    keys = sorted(counts)
    P = np.array(keys, dtype=np.int64).reshape(len(keys), n_angles)
    w = np.array([counts[k] for k in keys], dtype=np.int64)
    for _ in range(max_moves):
        best = None
        magnitude = np.abs(P)
        for b in range(n_angles):
            column = P[:, b]
            if not column.any():
                continue
            for a in range(n_angles):
                if a == b:
                    continue
                for sign in (1, -1):
                    change = int(w @ (np.abs(P[:, a] - sign * column) - magnitude[:, a]))
                    if change < 0 and (best is None or change < best[0]):
                        best = (change, a, b, sign)
        if best is None:
            break
        _, a, b, sign = best
        P[:, a] -= sign * P[:, b]
        A[b] = [x + sign * y for x, y in zip(A[b], A[a])]
    return tuple(tuple(row) for row in A)


def _inverse_transpose(A: tuple) -> tuple:
    """``A^{-T}`` of a unimodular integer matrix, as integer rows."""
    inverse = sympy.Matrix(A).inv().T
    if any(not x.is_Integer for x in inverse):
        raise ValueError("the angle basis is not unimodular")
    return tuple(tuple(int(x) for x in inverse.row(r)) for r in range(inverse.rows))


def change_angles(form: dict, A: tuple) -> dict:
    """The Fourier form in the new angles ``psi = A theta``: phases ``m = A^{-T} k``."""
    if not A:
        return dict(form)
    B = _inverse_transpose(A)
    cache = {}
    out = {}
    for (mono, k), c in form.items():
        if k not in cache:
            cache[k] = tuple(sum(b * x for b, x in zip(row, k)) for row in B)
        out[(mono, cache[k])] = c
    return out


def _chebyshev(m: int) -> tuple:
    """``(T_m, U_{m-1})`` as coefficient lists in ``cos`` (index = power),
    so ``cos(m x) = T_m(cos x)`` and ``sin(m x) = sin x U_{m-1}(cos x)``."""
    T = [[1], [0, 1]]
    U = [[0], [1]]  # U_{-1} = 0, U_0 = 1
    for j in range(2, m + 1):
        T.append([0] + [2 * c for c in T[j - 1]])
        for p, c in enumerate(T[j - 2]):
            T[j][p] -= c
        U.append([0] + [2 * c for c in U[j - 1]])
        for p, c in enumerate(U[j - 2]):
            U[j][p] -= c
    return T[m], U[m]


def product_form(form: dict, n_gens: int, n_angles: int) -> dict:
    """The polynomial ``{exponents: Fraction}`` in ``gens, cos(psi_1..n),
    sin(psi_1..n)`` (exponent tuple in that order) equal to the real Fourier
    form ``form``; each ``sin`` has degree at most 1.

    The angles are converted one at a time,
    ``e^{i m psi} = T_|m|(cos psi) + i sign(m) sin(psi) U_{|m|-1}(cos psi)``,
    merging equal terms after each, so the work follows the size of the result.
    """
    factor_cache = {}

    def factor(mj: int) -> list:
        # ((cos power, sin power), (re, im)) of e^{i mj psi}
        if mj not in factor_cache:
            T, U = _chebyshev(abs(mj))
            sign = 1 if mj > 0 else -1
            factor_cache[mj] = [((p, 0), (t, 0)) for p, t in enumerate(T) if t] + [
                ((p, 1), (0, sign * u)) for p, u in enumerate(U) if u
            ]
        return factor_cache[mj]

    denominator = 1
    for re, im in form.values():
        for part in (re, im):
            denominator = denominator * part.denominator // gcd(denominator, part.denominator)
    zero = (0,) * (2 * n_angles)
    state = {}
    for (mono, m), (re, im) in form.items():
        state[(mono + zero, m)] = (int(re * denominator), int(im * denominator))
    for j in range(n_angles):
        new = defaultdict(lambda: (0, 0))
        for (exps, m), (x, y) in state.items():
            mj = m[j]
            if mj == 0:
                a, b = new[(exps, m)]
                new[(exps, m)] = (a + x, b + y)
                continue
            rest = (*m[:j], 0, *m[j + 1 :])
            for (p, s), (u, w) in factor(mj):
                e = list(exps)
                e[n_gens + j] += p
                e[n_gens + n_angles + j] += s
                key = (tuple(e), rest)
                a, b = new[key]
                new[key] = (a + x * u - y * w, b + x * w + y * u)
        state = {k: v for k, v in new.items() if v != (0, 0)}
    result = {}
    for (exps, _), (x, y) in state.items():
        if y != 0:
            raise ValueError("product_form: the expression is not real")
        result[exps] = Fraction(x, denominator)
    return result


def pythagorean_pairs(gens: tuple) -> list[tuple[int, int]]:
    """``(index of sin(x), index of cos(x))`` for every opaque ``sin``/``cos``
    pair of one argument among ``gens``."""
    where = {g: k for k, g in enumerate(gens)}
    return [
        (where[g], where[sympy.cos(g.args[0])])
        for g in gens
        if isinstance(g, sympy.sin) and sympy.cos(g.args[0]) in where
    ]


def pythagorean_reduce(poly: dict, pairs: list[tuple[int, int]]) -> dict:
    """``poly`` with ``sin(x)^2 = 1 - cos(x)^2`` applied until every ``sin``
    of ``pairs`` has degree at most 1 (the canonical form for opaque angles)."""
    for s_index, c_index in pairs:
        out = defaultdict(Fraction)
        for mono, c in poly.items():
            p = mono[s_index]
            if p < 2:
                out[mono] += c
                continue
            # sin^p = sin^(p mod 2) (1 - cos^2)^(p // 2)
            half = p // 2
            for j in range(half + 1):
                e = list(mono)
                e[s_index] = p % 2
                e[c_index] += 2 * j
                out[tuple(e)] += c * ((-1) ** j) * _binomial(half, j)
        poly = {m: c for m, c in out.items() if c != 0}
    return poly


def _binomial(n: int, k: int) -> int:
    from math import comb

    return comb(n, k)
