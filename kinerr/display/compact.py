"""The compact sigma-form of a symbolic vector or matrix (docs/concepts.md#the-compact-sigma-form).

The full expressions of a kinerr model are long. :func:`compact_form` rewrites
a matrix exactly into a short top-level expression plus a list of named
subexpressions ``sigma1, sigma2, ...`` ("where:"), the presentation of the
seed study:

1. Every pair of symbols ``x`` and ``dx`` (a joint coordinate and its error,
   a length and its error) is read as one real value ``x + dx``, which is
   printed as ``(dx + x)``.
2. The trigonometric part is brought to its exact canonical (Fourier) form
   (:mod:`kinerr.display.trigpoly`) and the angles are changed to the integer
   combinations in which it is shortest: parallel revolute joints come out as
   one angle sum, ``sigma1 = dq2 + dq3 + dq4 + q2 + q3 + q4`` for the FANUC.
3. The resulting polynomial is factored greedily (pull out the monomial that
   saves most multiplications, recursively).
4. Every factored subexpression that occurs more than once, in any component,
   and is not trivially short, becomes a ``sigma``; every angle sum too.

Steps 2 and 3 work on the expanded polynomial, whose size grows exponentially
with the number of joints. They are attempted only within a size budget:
measured on the expression graph before anything is expanded, the size
written out (:data:`MAX_SIGMA_TREE_SIZE`) and a bound on the expanded terms
(:data:`MAX_EXPANDED_TERMS` per entry, :data:`MAX_TOTAL_EXPANDED_TERMS` for the
matrix); then the number of terms of the Fourier form, counted as it is made
and stopped at :data:`MAX_SIGMA_SPECTRUM`. Beyond it the form names only the common
subexpressions (exact too, less compact) and says so in :attr:`CompactForm.note`.
Every measure is a count, so the result does not depend on the machine.

Each step is an identity, so :meth:`CompactForm.expand` gives back an
expression equal to the input (the tests check this at many random points).
The numbering is deterministic: angle sums first, then the subexpressions in
the order they are first met, components in row-major order, inner before
outer.

>>> import sympy
>>> q2, q3, dq2, dq3 = sympy.symbols("q2 q3 dq2 dq3")
>>> a, b = q2 + dq2, q3 + dq3
>>> form = compact_form(sympy.Matrix([sympy.cos(a) * sympy.cos(b) - sympy.sin(a) * sympy.sin(b)]))
>>> print(form.to_text("x"))
x = c(σ1)
where:
  σ1 = dq2 + dq3 + q2 + q3
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from fractions import Fraction

import symengine as se
import sympy

from kinerr.robot import to_symengine, to_sympy
from kinerr.symbolic.cse import common_subexpressions, substitute_together, tree_size

from . import trigpoly
from .factoring import Factoring, factored_operations
from .printing import latex_of, matlab_of, text_of

#: A subexpression is named only if it has at least this many operations.
MIN_SIGMA_OPERATIONS = 3

SIGMA = "σ"


def sigma_symbol(k: int) -> sympy.Symbol:
    """The symbol ``σk``."""
    return sympy.Symbol(f"{SIGMA}{k}")


@dataclass(frozen=True)
class CompactForm:
    """A matrix written as a short expression in ``σ`` symbols plus their definitions.

    Attributes
    ----------
    expr : sympy.Matrix
        The matrix, same shape as the input, in the symbols of the input and
        ``σ1, σ2, ...``.
    where : tuple of (str, sympy.Expr)
        ``(name, definition)`` in order; a definition uses only the input's
        symbols and earlier ``σ``.
    note : str or None
        Why the trigonometric σ-form was not attempted (the size budget), when
        only common subexpressions are named; None for the σ-form.
    """

    expr: sympy.Matrix
    where: tuple
    note: str | None = None

    @property
    def sigmas(self) -> int:
        """Number of ``σ`` definitions."""
        return len(self.where)

    def expand(self) -> sympy.Matrix:
        """The full matrix back: every ``σ`` replaced by its definition."""
        out = self.expr
        for name, definition in reversed(self.where):
            out = out.xreplace({sympy.Symbol(name): definition})
        return out

    def components(self, name: str) -> list[tuple[str, sympy.Expr]]:
        """``(label, expression)`` per component: ``name_x..z`` for a 3-vector,
        ``name_ab`` for a matrix, ``name_k`` otherwise."""
        return [
            (f"{name}_{index}" if index else name, e) for index, e in zip(component_indices(self.expr.shape), self.expr)
        ]

    def to_text(self, name: str = "M") -> str:
        """Unicode text for a terminal: ``s(x)``, ``c(x)``, ``q̇1``, ``σ1``."""
        lines = [f"{label} = {text_of(e)}" for label, e in self.components(name)]
        if self.where:
            lines.append("where:")
            lines.extend(f"  {sigma} = {text_of(d)}" for sigma, d in self.where)
        return "\n".join(lines)

    def latex_rows(self, name: str = "M") -> list[str]:
        """The rows of an ``align*`` environment (without ``\\\\``): the
        components, ``\\intertext{where:}``, then the definitions."""
        rows = [
            f"{latex_component_label(name, index)} &= {latex_of(e, wrap=True)}"
            for index, e in zip(component_indices(self.expr.shape), self.expr)
        ]
        if self.where:
            rows.append(r"\intertext{where:}")
            rows.extend(f"{latex_of(sympy.Symbol(s))} &= {latex_of(d, wrap=True)}" for s, d in self.where)
        return rows

    def to_latex(self, name: str = "M") -> str:
        """A LaTeX fragment (needs amsmath): one ``align*`` environment."""
        return align_environment(self.latex_rows(name))

    def to_markdown(self, name: str = "M") -> str:
        """Markdown with ``$$...$$`` display blocks (one per component and definition)."""
        parts = [
            f"$$\n{latex_component_label(name, index)} = {latex_of(e)}\n$$"
            for index, e in zip(component_indices(self.expr.shape), self.expr)
        ]
        if self.where:
            parts.append("where:")
            parts.extend(f"$$\n{latex_of(sympy.Symbol(s))} = {latex_of(d)}\n$$" for s, d in self.where)
        return "\n\n".join(parts)

    def to_strings(self) -> dict:
        """JSON-ready: ``{"expr": [...] (nested for a matrix), "where": {"σ1": "...", ...}}``,
        expressions in SymPy's syntax (``sin``, ``cos``, ``**``)."""
        rows = [[str(e) for e in row] for row in self.expr.tolist()]
        expr = [row[0] for row in rows] if self.expr.cols == 1 else rows
        return {"expr": expr, "where": {s: str(d) for s, d in self.where}}

    def to_matlab(self) -> dict:
        """MATLAB syntax (``^``, ``sigma1``): ``{"expr": "[..; ..]", "where": {"sigma1": "..."}}``."""
        return {"expr": matlab_of(self.expr), "where": {s.replace(SIGMA, "sigma"): matlab_of(d) for s, d in self.where}}

    def _repr_latex_(self) -> str:
        """Jupyter: one ``align*`` environment (MathJax has no ``\\intertext``)."""
        rows = [r"&\text{where:}" if r == r"\intertext{where:}" else r for r in self.latex_rows("M")]
        return align_environment(rows)


def component_indices(shape: tuple) -> list[str]:
    rows, cols = shape
    if rows == cols == 1:
        return [""]
    if cols == 1 and rows == 3:
        return ["x", "y", "z"]
    if cols == 1:
        return [str(a + 1) for a in range(rows)]
    return [f"{a + 1}{b + 1}" for a in range(rows) for b in range(cols)]


def latex_component_label(name: str, index: str) -> str:
    """``name`` (LaTeX) with the component index as a subscript."""
    return f"{{{name}}}_{{{index}}}" if index else name


def align_environment(rows: list[str]) -> str:
    body = []
    for k, row in enumerate(rows):
        last = k == len(rows) - 1 or rows[k + 1].startswith(r"\intertext")
        body.append(row if last or row.startswith(r"\intertext") else row + r" \\")
    return "\\begin{align*}\n" + "\n".join(body) + "\n\\end{align*}"


# ---------------------------------------------------------------- reading in


def _real_value_pairs(symbols) -> list[tuple[sympy.Symbol, sympy.Symbol]]:
    """``(x, dx)`` for every symbol ``x`` whose error ``dx`` is also present."""
    names = {s.name: s for s in symbols}
    return [(names[n], names["d" + n]) for n in sorted(names) if "d" + n in names]


#: Above this bound on the number of expanded terms of one entry, the
#: trigonometric canonical form is skipped and only common subexpressions are
#: named (the result is still exact, just less compact).
MAX_EXPANDED_TERMS = 20000
#: The same budget for all the entries of a matrix together: the σ-form's
#: time grows with the total (reading the expansion in, its Fourier form,
#: the factoring). The tool in {0} of every built-in robot with its own error
#: model (what ``kinerr derive`` shows by default) is within it where it was
#: within the bound per entry (the largest, the Adept Cobra's v: 14,368); a
#: 10-joint chain's angular velocity (30,239: 10 s) is not, nor are some
#: intermediate frames and "full" error models of the built-in robots whose
#: σ-forms took a minute or more (the Franka Panda's frame {6} v_dot, 47,501:
#: 60 s; the FANUC LR Mate 200iD's frame {5} rotation, "full" model, 74,691: 137 s).
MAX_TOTAL_EXPANDED_TERMS = 20000
#: Within those bounds, the σ-form is still given up as soon as the Fourier
#: forms of the entries (:func:`kinerr.display.trigpoly.fourier_form`) reach
#: more than this many terms together: the Fourier form, its product form and
#: the factoring take time and memory in proportion to it (a 15-joint chain's
#: rotation has 844,000: a minute and 1 GB), and the bounds on the expanded
#: terms do not see it (the terms of a product of sines and cosines of k angles
#: give up to 2^k Fourier terms each). The largest σ-form of a built-in robot
#: with its own error model, in any frame (the Franka Panda's rotation), has 207,391.
MAX_SIGMA_SPECTRUM = 250_000
#: The σ-form is not attempted for a matrix with more than this many nodes
#: written out as trees (:func:`kinerr.symbolic.cse.tree_size`, measured on
#: the graph), before the substitution of the real values and the bound
#: above: SymEngine's substitution and the walks below can take time
#: exponential in the depth of such expressions. The largest σ-form of a
#: built-in robot (any frame and error model) has 109,549.
MAX_SIGMA_TREE_SIZE = 10**6
#: Above this many nodes written out as trees, the common subexpressions are
#: found by :func:`kinerr.symbolic.cse.common_subexpressions` (linear in the
#: size of the expression graph) instead of SymEngine's ``cse``, which can take
#: time exponential in the depth of such expressions. No built-in robot, in any
#: frame and error model, comes near (the largest quantity, the Franka Panda's
#: v_dot with the "full" error model and gravity, has 3.2e7).
MAX_CSE_TREE_SIZE = 10**8


def expanded_size_bound(expr, memo: dict | None = None, cap: int = 10**9) -> int:
    """An upper bound on the number of terms of ``expand(expr)`` (SymEngine),
    from the tree alone: sums add, products multiply, powers raise."""
    memo = {} if memo is None else memo
    if expr in memo:
        return memo[expr]
    if isinstance(expr, se.Add):
        out = min(cap, sum(expanded_size_bound(a, memo, cap) for a in expr.args))
    elif isinstance(expr, se.Mul):
        out = 1
        for a in expr.args:
            out = min(cap, out * expanded_size_bound(a, memo, cap))
    elif isinstance(expr, se.Pow) and expr.args[1].is_Integer and int(expr.args[1]) > 0:
        out = min(cap, expanded_size_bound(expr.args[0], memo, cap) ** int(expr.args[1]))
    else:
        out = 1
    memo[expr] = out
    return out


def _substituted(entries: list, substitution: dict) -> list:
    """Entries (SymEngine) with ``substitution`` applied, in one call: a
    subexpression shared by several entries stays shared (one by one, each
    entry would get its own copy, and the walks below would compare the copies
    as trees, in time exponential in the depth)."""
    se_sub = {to_symengine(k): to_symengine(v) for k, v in substitution.items()}
    return substitute_together([to_symengine(e) for e in entries], se_sub)


# ---------------------------------------------------------------- the form


def compact_form(matrix, min_sigma_operations: int = MIN_SIGMA_OPERATIONS) -> CompactForm:
    """The compact ``σ``-form of a SymPy or SymEngine matrix (or vector).

    The steps are those of the module docstring: the real values ``x + dx``,
    the trigonometric canonical form in the best angles, the greedy factoring
    (:class:`kinerr.display.factoring.Factoring`), then the names: the angle
    sums first, then the repeated subexpressions. Beyond the size budget
    (module docstring) only the common subexpressions are named.

    Parameters
    ----------
    matrix : sympy.Matrix or symengine.Matrix
        Any shape; entries polynomial in symbols and in ``sin``/``cos`` of
        integer combinations of symbols (other parts are kept as they are).
        The units are the expressions' own (kinerr's models: lengths in mm,
        angles in rad).
    min_sigma_operations : int
        A repeated subexpression is named only if it has at least this many
        arithmetic operations.

    Returns
    -------
    CompactForm
        Exactly equal to ``matrix`` once the ``σ`` are substituted back.

    Raises
    ------
    kinerr.errors.KinerrError
        Not raised: an input beyond the size budget gives the form with only
        the common subexpressions named, and :attr:`CompactForm.note` says why.
        A caller that prints the result checks its size first
        (:func:`kinerr.display.printing.require_printable`).
    """
    rows, cols = matrix.shape
    entries = [to_symengine(e) for row in matrix.tolist() for e in row]
    if tree_size(entries, cap=MAX_SIGMA_TREE_SIZE + 1) > MAX_SIGMA_TREE_SIZE:
        return _cse_form(rows, cols, entries, f"more than {MAX_SIGMA_TREE_SIZE:,} nodes written out as trees")
    preferred, substitution, shown = _real_values(entries)
    substituted = _substituted(entries, substitution)
    note = sigma_budget_note(substituted)
    if note is not None:
        return _cse_form(rows, cols, entries, note)
    trig = _trig_polynomials(substituted, preferred)
    if trig is None:
        return _cse_form(rows, cols, entries, f"more than {MAX_SIGMA_SPECTRUM:,} Fourier terms")
    angle_exprs = trig.angle_expressions(shown)
    var_symbols = [sympy.Symbol(f"_kinerr_v{j}") for j in range(trig.n_vars)]
    factoring = Factoring(trig.n_vars)
    tops = [factoring._scaled_child(poly, None) if poly else None for poly in trig.polys]
    named = _repeated_subexpressions(factoring, tops, min_sigma_operations)
    where, display = _sigma_display(trig, angle_exprs, var_symbols, shown)
    builder = _Builder(factoring.structure, var_symbols)
    for key in named:
        definition = builder.build(key).xreplace(display)
        symbol = sigma_symbol(len(where) + 1)
        where.append((symbol.name, definition))
        builder.sigma_of[key] = symbol
    out = [sympy.Integer(0) if top is None else builder.term(*top).xreplace(display) for top in tops]
    return CompactForm(expr=sympy.Matrix(rows, cols, out), where=tuple(where))


def _real_values(entries: list) -> tuple[list, dict, dict]:
    """Every pair ``x``, ``dx`` of the entries' symbols as one real value
    ``_kinerr_real_x``: the real values (the preferred angles), the
    substitution ``x -> real - dx`` and how each real value is printed, ``dx + x``."""
    free = {to_sympy(s) for e in entries for s in e.free_symbols}
    pairs = _real_value_pairs(free)
    real = {x: sympy.Symbol(f"_kinerr_real_{x.name}") for x, _ in pairs}
    substitution = {x: real[x] - dx for x, dx in pairs}
    shown = {real[x]: dx + x for x, dx in pairs}  # how a real value is printed
    return [real[x] for x, _ in pairs], substitution, shown


@dataclass(frozen=True)
class _TrigPolynomials:
    """The entries as polynomials in generators, then ``cos`` and ``sin`` of the chosen angles.

    ``A`` (one row per angle ``psi_j``: its integer combination of
    ``variables.angles``); a monomial's exponents are those of the
    ``n_gens`` generators, then of ``cos(psi_j)``, then of ``sin(psi_j)``.
    """

    variables: object
    A: list
    polys: list
    n_gens: int
    n_angles: int

    @property
    def n_vars(self) -> int:
        return self.n_gens + 2 * self.n_angles

    def angle_expressions(self, shown: dict) -> list:
        """Each ``psi_j`` as a sum of the angles, the real values printed as ``shown``."""
        angles = self.variables.angles
        return [
            sum((k * angles[j] for j, k in enumerate(row) if k), sympy.Integer(0)).xreplace(shown) for row in self.A
        ]

    def uses_angle(self, mono: tuple, j: int) -> int:
        return mono[self.n_gens + j] or mono[self.n_gens + self.n_angles + j]


def _trig_polynomials(substituted: list, preferred: list) -> _TrigPolynomials | None:
    """The expanded entries in their exact canonical form, with the angles
    changed to the integer combinations in which it is shortest
    (:mod:`kinerr.display.trigpoly`); None beyond :data:`MAX_SIGMA_SPECTRUM`
    Fourier terms."""
    expanded = [to_sympy(se.expand(e)) for e in substituted]
    variables = trigpoly.trig_variables(expanded, preferred=preferred)
    forms = _fourier_forms(expanded, variables)
    if forms is None:
        return None
    n_gens, n_angles = len(variables.gens), len(variables.angles)
    A = trigpoly.choose_angle_basis(forms, n_angles)
    pairs_opaque = trigpoly.pythagorean_pairs(variables.gens)
    polys = [
        trigpoly.pythagorean_reduce(trigpoly.product_form(trigpoly.change_angles(f, A), n_gens, n_angles), pairs_opaque)
        for f in forms
    ]
    return _TrigPolynomials(variables=variables, A=A, polys=polys, n_gens=n_gens, n_angles=n_angles)


def _repeated_subexpressions(factoring: Factoring, tops: list, min_sigma_operations: int) -> list:
    """The keys of the factored polynomials met more than once with at least
    ``min_sigma_operations`` operations, inner before outer."""
    # count occurrences: a repeated polynomial is defined once, so its
    # children are counted on its first visit only
    counts = defaultdict(int)
    order = []

    def visit(key):
        counts[key] += 1
        if counts[key] == 1:
            for _, _, child in factoring.structure[key]:
                if child is not None:
                    visit(child)
            order.append(key)  # post-order: inner first

    for top in tops:
        if top is not None and top[2] is not None:
            visit(top[2])
    memo = {}
    return [
        k for k in order if counts[k] > 1 and factored_operations(factoring.structure, k, memo) >= min_sigma_operations
    ]


def _sigma_display(trig: _TrigPolynomials, angle_exprs: list, var_symbols: list, shown: dict) -> tuple[list, dict]:
    """The angle sums used anywhere, named ``σ1, σ2, ...`` first (in the order
    first used), and how each polynomial variable is printed: its generator,
    or ``cos``/``sin`` of its angle (or of the angle's ``σ``)."""
    used_angles = set()
    for poly in trig.polys:
        for mono in poly:
            for j in range(trig.n_angles):
                if trig.uses_angle(mono, j):
                    used_angles.add(j)
    angle_sigmas = [j for j in range(trig.n_angles) if j in used_angles and sum(abs(k) for k in trig.A[j]) > 1]
    angle_sigmas.sort(key=lambda j: _first_use(trig.polys, trig.n_gens, trig.n_angles, j))

    where = []
    angle_shown = list(angle_exprs)
    for j in angle_sigmas:
        symbol = sigma_symbol(len(where) + 1)
        where.append((symbol.name, angle_exprs[j]))
        angle_shown[j] = symbol
    # the display of each variable: generators, then cos(psi_j), then sin(psi_j)
    display = {}
    for j, g in enumerate(trig.variables.gens):
        display[var_symbols[j]] = g.xreplace(shown)
    for j in range(trig.n_angles):
        display[var_symbols[trig.n_gens + j]] = sympy.cos(angle_shown[j])
        display[var_symbols[trig.n_gens + trig.n_angles + j]] = sympy.sin(angle_shown[j])
    return where, display


class _Builder:
    """The SymPy expressions of factored polynomials (``structure`` of
    :class:`Factoring`) in the variables ``var_symbols``; a polynomial in
    ``sigma_of`` is its ``σ``."""

    def __init__(self, structure: dict, var_symbols: list):
        self.structure = structure
        self.var_symbols = var_symbols
        self.built = {}
        self.sigma_of = {}

    def monomial(self, m: tuple):
        out = sympy.Integer(1)
        for j, e in enumerate(m):
            if e:
                out *= self.var_symbols[j] ** e
        return out

    def term(self, c: Fraction, m: tuple, child):
        """``c * m * child``, one term of a factored polynomial."""
        return _coefficient(c) * self.monomial(m) * (self.build(child) if child is not None else 1)

    def build(self, key):
        if key in self.sigma_of:
            return self.sigma_of[key]
        if key not in self.built:
            self.built[key] = sympy.Add(*[self.term(c, m, child) for c, m, child in self.structure[key]])
        return self.built[key]


def _fourier_forms(expanded: list, variables) -> list | None:
    """The Fourier forms of the entries, or None once they have more than
    :data:`MAX_SIGMA_SPECTRUM` terms together (the work stops there)."""
    forms = []
    remaining = MAX_SIGMA_SPECTRUM
    for e in expanded:
        try:
            form = trigpoly.fourier_form(e, variables, max_terms=remaining)
        except trigpoly.SpectrumTooLarge:
            return None
        remaining -= len(form)
        forms.append(form)
    return forms


def sigma_budget_note(entries) -> str | None:
    """None if the trigonometric σ-form of ``entries`` (SymEngine, with the
    real values substituted) is within the size budget, else why not. The
    bound is computed on the expression graph, before anything is expanded."""
    memo = {}
    cap = 10 * MAX_TOTAL_EXPANDED_TERMS
    bounds = [expanded_size_bound(e, memo, cap) for e in entries]
    if max(bounds, default=0) > MAX_EXPANDED_TERMS:
        return f"more than {MAX_EXPANDED_TERMS:,} expanded terms in an entry"
    if sum(bounds) > MAX_TOTAL_EXPANDED_TERMS:
        return f"more than {MAX_TOTAL_EXPANDED_TERMS:,} expanded terms in all"
    return None


def _cse_form(rows: int, cols: int, entries: list, note: str | None = None) -> CompactForm:
    """Fallback for very large entries: common subexpressions only (SymEngine's
    cse; for the largest, :func:`kinerr.symbolic.cse.common_subexpressions`,
    whose intermediates are named ``σ1, σ2, ...`` directly)."""
    if tree_size(entries, cap=MAX_CSE_TREE_SIZE + 1) > MAX_CSE_TREE_SIZE:
        replacements, reduced = common_subexpressions(entries, prefix=SIGMA, first=1)
        where = tuple((str(symbol), to_sympy(definition)) for symbol, definition in replacements)
        out = [to_sympy(e) for e in reduced]
        return CompactForm(expr=sympy.Matrix(rows, cols, out), where=where, note=note)
    replacements, reduced = se.cse(entries)
    rename = {}
    where = []
    for k, (symbol, definition) in enumerate(replacements, start=1):
        sigma = sigma_symbol(k)
        where.append((sigma.name, to_sympy(definition).xreplace(rename)))
        rename[to_sympy(symbol)] = sigma
    out = [to_sympy(e).xreplace(rename) for e in reduced]
    return CompactForm(expr=sympy.Matrix(rows, cols, out), where=tuple(where), note=note)


def _coefficient(c: Fraction) -> sympy.Rational:
    return sympy.Rational(c.numerator, c.denominator)


def _first_use(polys, n_gens, n_angles, j) -> tuple:
    for k, poly in enumerate(polys):
        for mono in sorted(poly):
            if mono[n_gens + j] or mono[n_gens + n_angles + j]:
                return (k,)
    return (len(polys),)
