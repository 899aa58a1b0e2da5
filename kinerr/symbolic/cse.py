"""Common subexpressions of large SymEngine expressions, in time linear in their size.

A derived model is a directed acyclic graph: the recursion reuses every
earlier result, so the expressions of a long chain share their subtrees, and
written out as trees they grow exponentially with the number of joints.
:func:`common_subexpressions` names every subexpression that is used more
than once and returns a straight-line program, walking each distinct node
once (a dictionary keyed by the expression).

SymEngine's own ``cse`` is not used for large inputs: its hash of sums and
products combines the hashes of the terms by exclusive or, and the names of
the model's symbols (``l150``, ``dl150``, ``l151``, ``dl151``) hash to
values that cancel, so that large distinct subexpressions collide
(``X (dl150 + l150)`` and ``X (dl151 + l151)`` of a 151-joint chain). Its
ordered sets then fall back to ``compare``, which walks both graphs as
trees, without sharing: the time is exponential in the depth, and a
``kinerr analyze`` of such a chain did not finish. Equality (``==``, what a
Python dictionary uses on a collision) stops at the first shared node, so
the walk here stays linear as long as the graph's subexpressions are shared
(not rebuilt separately, see :func:`substitute_together`).
"""

from __future__ import annotations

import symengine as se

from kinerr.robot import to_symengine

#: A subexpression nested deeper than this (in operations, not counting the
#: named ones) is named even when it is used once, so that every definition
#: stays short enough to print and to read.
MAX_INLINE_DEPTH = 12


def dag_size(expressions, cap: int | None = None) -> int:
    """Number of distinct subexpressions (nodes of the graph) of ``expressions``;
    the walk stops once it has counted more than ``cap``."""
    seen = set()
    stack = list(expressions)
    while stack:
        x = stack.pop()
        if x in seen:
            continue
        seen.add(x)
        if cap is not None and len(seen) > cap:
            break
        stack.extend(x.args)
    return len(seen)


def substitute_together(expressions, substitution: dict) -> list:
    """``[e.subs(substitution) for e in expressions]`` in one SymEngine call,
    so that a subexpression shared by several expressions stays one object in
    the results (substituted one by one, each result would have its own copy,
    and comparing the copies walks them as trees)."""
    expressions = [to_symengine(e) for e in expressions]
    if not expressions or not substitution:
        return expressions
    bundle = se.Function("_kinerr_bundle")(*expressions)
    return list(bundle.subs(substitution).args)


def common_subexpressions(
    expressions, prefix: str = "_kinerr_t", leaf=None, max_depth: int = MAX_INLINE_DEPTH, first: int = 0
) -> tuple[list, list]:
    """A straight-line program for ``expressions``.

    Parameters
    ----------
    expressions : sequence of SymEngine expressions
    prefix, first : str, int
        The names of the intermediate symbols: ``prefix<first>, prefix<first + 1>, ...``.
    leaf : callable, optional
        ``leaf(x)`` replaces an atom ``x`` (a symbol or a number) in the
        result, as the names of the arguments of generated code.
    max_depth : int
        See :data:`MAX_INLINE_DEPTH`.

    Returns
    -------
    (replacements, reduced)
        ``replacements``: ``[(symbol, definition), ...]``, each definition in
        the input's symbols and earlier intermediates only; ``reduced``: the
        expressions in the same terms. Substituting the definitions back, last
        first, gives the expressions exactly. The order is deterministic: the
        graph is walked depth first, arguments in SymEngine's order, and a
        node is defined after the nodes it uses.
    """
    expressions = [to_symengine(e) for e in expressions]
    children = {}
    uses = {}
    order = []
    stack = [(e, False) for e in reversed(expressions)]
    while stack:
        x, done = stack.pop()
        if done:
            order.append(x)
            continue
        if x in children:
            uses[x] += 1
            continue
        args = x.args
        children[x] = args
        uses[x] = 1
        stack.append((x, True))
        stack.extend((a, False) for a in reversed(args))
    rebuilt = {}
    depth = {}
    replacements = []
    for x in order:
        args = children[x]
        if not args:
            rebuilt[x] = x if leaf is None else leaf(x)
            depth[x] = 0
            continue
        new_args = [rebuilt[a] for a in args]
        new = x.func(*new_args)
        d = 1 + max(depth[a] for a in args)
        if new.args and (uses[x] > 1 or d > max_depth):
            symbol = se.Symbol(f"{prefix}{first + len(replacements)}")
            replacements.append((symbol, new))
            rebuilt[x] = symbol
            depth[x] = 0
        else:
            rebuilt[x] = new
            depth[x] = d if new.args else 0
    return replacements, [rebuilt[e] for e in expressions]


def tree_size(expressions, cap: int = 10**12) -> int:
    """Number of nodes of ``expressions`` written out as trees (shared
    subexpressions counted at every use), at most ``cap``; computed on the
    graph, in time linear in its size. It bounds the work of any walk that
    does not share (SymEngine's ``compare``, printing, conversion to SymPy)."""
    sizes = {}
    stack = [(e, False) for e in expressions]
    while stack:
        x, done = stack.pop()
        if done:
            sizes[x] = min(cap, 1 + sum(sizes[a] for a in x.args))
            continue
        if x in sizes:
            continue
        sizes[x] = None  # on the stack
        stack.append((x, True))
        stack.extend((a, False) for a in x.args if a not in sizes)
    return min(cap, sum(sizes[e] for e in expressions))
