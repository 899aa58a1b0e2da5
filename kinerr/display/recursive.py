"""The recursive form of a model: the recursion itself, link by link.

The closed form of a 6- or 7-joint robot's ``v``, ``v_dot`` or joint torques
runs to hundreds of ``σ`` definitions: exact, but not readable. The recursive
form (Khalil's "customized" symbolic model, as SYMORO writes it) is the
recursion of docs/concepts.md#the-direct-kinematic-model and
docs/concepts.md#the-inverse-dynamic-model-newton-euler written out as a straight-line program:
named intermediate variables, each a small expression of the model's symbols
and earlier variables, link by link, with every product by 0 or 1 and every
term that vanishes removed, and the outputs last.

It is built by running the recursion on symbols, step by step, with the
per-link equations of :mod:`kinerr.symbolic` (:func:`~kinerr.symbolic.propagate`,
:func:`~kinerr.symbolic.body_wrench`, :func:`~kinerr.symbolic.backward_step`,
:func:`~kinerr.symbolic.joint_torque`, :func:`~kinerr.symbolic.drive_torque`)
fed with the variables of the previous step; never from the expanded closed
form. Each step costs the same whatever ``n``: the program's length and its
operation count grow linearly with the number of joints.

Names (frames as in docs/concepts.md#frames: ``{0}`` base, ``{i}`` link ``i``, ``{n+1}`` tool;
``c`` a component ``x``, ``y``, ``z``; ``ab`` a matrix entry, rows and columns 1..3):

==================  =====================================================================
``S3``, ``C3``      ``sin``, ``cos`` of joint 3's real coordinate ``q3 + dq3`` (rad)
``S3_1``, ``C3_1``  other sines and cosines of ``T(2,3)`` (fixed rotations with errors)
``R3_ab``           entry ``ab`` of ``R(2,3)``, the rotation of ``{3}`` in ``{2}``
``r3c``             ``r(2,3)``, the origin of ``{3}`` in ``{2}`` (mm)
``w3c``, ``v3c``    angular (rad/s) and linear (mm/s) velocity of ``{3}``, in ``{3}``
``wd3c``, ``vd3c``  their derivatives (rad/s^2, mm/s^2), in ``{3}``
``R0_3_ab``         entry ``ab`` of ``R(0,3)``
``p0_3c``           ``r(0,3)``, the origin of ``{3}`` in ``{0}`` (mm)
``U3_k``            the ``k``-th subexpression shared by the equations of step 3
``F3c``, ``N3c``    Newton force (N) and Euler moment about the centre of mass (N m), in ``{3}``
``f3c``, ``n3c``    force (N) and moment about the origin of ``{3}`` (N m) on link 3 from link 2
``tau3``            joint 3's torque, N m (N for a prismatic joint): an output
==================  =====================================================================

A component that is identically zero is not defined, and its uses vanish; one
that is a copy of a symbol or variable (or its negative) is not defined either:
its uses are the symbol itself. A name that a robot's own symbol already has
gets a trailing ``_``. The outputs are named as in the closed form
(``v_x``, ``rotation_12``, ``tau_3``).

Operation counts (:class:`Operations`): a sum of ``k`` terms is ``k - 1``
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

import re
from dataclasses import dataclass

import symengine as se

from kinerr.robot import to_symengine
from kinerr.symbolic import (
    QUANTITIES,
    BodyWrench,
    DynamicModel,
    KinematicModel,
    LinkState,
    backward_step,
    base_state,
    body_wrench,
    drive_torque,
    joint_torque,
    propagate,
    si_length,
    skew_matrix,
)
from kinerr.symbolic.cse import common_subexpressions

from .compact import align_environment, component_indices, latex_component_label
from .derivation import QUANTITY_INFO, frame_labels, frame_matrices, latex_name
from .printing import latex_of, text_of

_XYZ = ("x", "y", "z")
_STATE_FIELDS = {"v": "v", "omega": "w", "v_dot": "vd", "omega_dot": "wd"}
#: A subexpression of one step is never too deep to stay in its expression.
_NO_DEPTH_LIMIT = 10**9


# ------------------------------------------------------------------ counting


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


# ------------------------------------------------------------------ the result


@dataclass(frozen=True)
class Assignment:
    """``name = expr``: ``expr`` in the model's symbols and earlier variables."""

    name: str
    expr: se.Basic
    section: str


@dataclass(frozen=True)
class RecursiveForm:
    """A model as its recursion: assignments link by link, then the outputs.

    Attributes
    ----------
    title : str
    n : int
        Number of joints.
    frame : int
        0 (tool in ``{0}``) or ``i`` (frame ``{i}`` in itself); 0 for the torques.
    quantities : tuple of str
        Of :data:`kinerr.symbolic.QUANTITIES`, or ``("tau",)``.
    assignments : tuple of Assignment
        In order: each uses only the model's symbols and earlier names.
    outputs : dict of str to list of (label, expression)
        Per quantity, its components (``v_x``, ``rotation_12``, ``tau_3``), in
        the assignments' names.
    operations, closed_operations : Operations
        Of this form, and of the closed form written out (module docstring).
    gravity : str or None
        How ``vd_0`` was seeded, for the header (None: ``vd_0 = 0``).
    """

    title: str
    n: int
    frame: int
    quantities: tuple
    assignments: tuple
    outputs: dict
    operations: Operations
    closed_operations: Operations
    gravity: str | None = None

    def heading(self, quantity: str) -> str:
        if quantity == "tau":
            return "joint torques [N m; N for a prismatic joint]"
        description, unit, _, _ = QUANTITY_INFO[quantity]
        expressed, which = frame_labels(self.n, self.frame)
        if quantity in ("position", "rotation"):
            where = f"of frame {{{which}}} in {{0}}"
        else:
            where = f"of frame {{{which}}}, expressed in {{{expressed}}}"
        return f"{description} {where}" + (f" [{unit}]" if unit != "1" else "")

    def _latex_output(self, quantity: str, label: str) -> str:
        if quantity == "tau":
            return rf"\tau_{{{label.split('_')[1]}}}"
        index = label.split("_", 1)[1] if "_" in label else ""
        return latex_component_label(latex_name(quantity, self.n, self.frame), index)

    def latex_names(self) -> dict:
        """``{variable: LaTeX}`` for the printers."""
        return {a.name: latex_variable(a.name) for a in self.assignments}

    def sections(self) -> list[tuple[str, list]]:
        """``[(section, [Assignment, ...]), ...]`` in order."""
        out = []
        for a in self.assignments:
            if not out or out[-1][0] != a.section:
                out.append((a.section, []))
            out[-1][1].append(a)
        return out

    def operations_text(self) -> str:
        return (
            f"recursive form: {self.operations.to_text()}; closed form written out: {self.closed_operations.to_text()}"
        )

    def header_lines(self) -> list[str]:
        what = "joint torques" if self.quantities == ("tau",) else self.frame_description()
        lines = [
            f"{self.title}: {what}, recursive form ({len(self.assignments)} assignments)",
            "angles in rad, lengths in mm; s(x) = sin(x), c(x) = cos(x)",
        ]
        if self.gravity:
            lines.append(self.gravity)
        return lines

    def frame_description(self) -> str:
        _, which = frame_labels(self.n, self.frame)
        return f"tool frame {{{which}}} in frame {{0}}" if self.frame == 0 else f"frame {{{which}}} in itself"

    def to_text(self) -> str:
        lines = [*self.header_lines(), "operations: " + self.operations_text(), ""]
        for section, assignments in self.sections():
            lines.append(section + ":")
            lines.extend(f"  {a.name} = {text_of(a.expr)}" for a in assignments)
            lines.append("")
        for q in self.quantities:
            lines.append(self.heading(q) + ":")
            lines.extend(f"  {label} = {text_of(e)}" for label, e in self.outputs[q])
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"

    def latex_blocks(self, wrap: bool = True) -> list[tuple[str, list[str]]]:
        """``[(title, rows), ...]``: one block per section, then one per quantity,
        each row ``lhs &= rhs`` in LaTeX (``wrap``: long right-hand sides broken)."""
        names = self.latex_names()  # once: every row is printed with the same names
        blocks = [
            (section, [f"{latex_variable(a.name)} &= {latex_of(a.expr, wrap=wrap, names=names)}" for a in assignments])
            for section, assignments in self.sections()
        ]
        for q in self.quantities:
            rows = [
                f"{self._latex_output(q, label)} &= {latex_of(e, wrap=wrap, names=names)}"
                for label, e in self.outputs[q]
            ]
            blocks.append((self.heading(q), rows))
        return blocks

    def latex_body(self) -> str:
        """The program as ``align*`` environments: one per section, then one per quantity."""
        parts = [f"% {title}\n" + align_environment(rows) for title, rows in self.latex_blocks()]
        return "\n\n".join(parts) + "\n"

    def to_latex(self, fragment: bool = False) -> str:
        """A complete LaTeX document (``amsmath``), or only the equations."""
        ops = _latex_text(self.operations_text())
        if fragment:
            return f"% kinerr: {self.title}, recursive form; {self.operations_text()}\n" + self.latex_body()
        body = [
            f"\\subsection*{{{_latex_text(title)}}}\n" + align_environment(rows) for title, rows in self.latex_blocks()
        ]
        header = self.header_lines()
        return (
            "\\documentclass[10pt]{article}\n\\usepackage{amsmath}\n\\allowdisplaybreaks\n"
            "\\setlength{\\textwidth}{16cm}\\setlength{\\oddsidemargin}{0cm}\n"
            "\\begin{document}\n"
            f"\\section*{{{_latex_text(header[0])}}}\n"
            "Angles are in radians, lengths in mm; $\\mathrm{s}(x) = \\sin x$, $\\mathrm{c}(x) = \\cos x$; "
            "$dq_{i}$ and $dl_{j}$ are the errors of $q_{i}$ and $l_{j}$. "
            + "".join(_latex_text(line) + ". " for line in header[2:])
            + f"Operations: {ops}.\n\n"
            + "\n\n".join(body)
            + "\n\\end{document}\n"
        )

    def _repr_latex_(self) -> str:
        """Jupyter: one ``align*`` environment (MathJax), a heading row per link and per quantity."""
        rows = []
        for title, block in self.latex_blocks():
            rows.append(rf"&\text{{{_latex_text(title)}}}")
            rows.extend(block)
        return align_environment(rows)

    def to_markdown(self) -> str:
        parts = [
            f"# {self.header_lines()[0]}",
            "Angles in rad, lengths in mm; $\\mathrm{s}(x) = \\sin x$, $\\mathrm{c}(x) = \\cos x$.",
        ]
        parts.extend(self.header_lines()[2:])
        parts.append("Operations: " + self.operations_text() + ".")
        for title, rows in self.latex_blocks(wrap=False):
            parts.append(f"## {title}\n\n$$\n\\begin{{aligned}}\n" + " \\\\\n".join(rows) + "\n\\end{aligned}\n$$")
        return "\n\n".join(parts) + "\n"

    def to_dict(self) -> dict:
        """JSON-ready: the assignments ``[[name, expr], ...]`` in order (SymEngine's
        syntax), the outputs per quantity, and the operation counts."""
        return {
            "assignments": [[a.name, str(a.expr)] for a in self.assignments],
            "sections": [[section, len(items)] for section, items in self.sections()],
            "outputs": {q: {label: str(e) for label, e in self.outputs[q]} for q in self.quantities},
            "operations": {
                "recursive": self.operations.to_dict(),
                "closed_written_out": self.closed_operations.to_dict(),
            },
        }


_LATEX_STEMS = {"w": r"\omega", "wd": r"\dot{\omega}", "vd": r"\dot{v}", "tau": r"\tau"}
_VARIABLE = re.compile(r"^([A-Za-z]+)(\d.*)$")


def latex_variable(name: str) -> str:
    """LaTeX of a variable of the recursive form: ``wd3x`` -> ``\\dot{\\omega}_{3x}``,
    ``R0_3_12`` -> ``{}^{0}R_{3,12}``, ``U3_1`` -> ``U_{3,1}``; a trailing ``_`` is a prime.

    >>> latex_variable("wd3x"), latex_variable("R0_3_12"), latex_variable("U3_1")
    ('\\\\dot{\\\\omega}_{3x}', '{}^{0}R_{3,12}', 'U_{3,1}')
    """
    bare = name.rstrip("_")
    primes = "'" * (len(name) - len(bare))
    if bare.startswith(("R0_", "p0_")):
        _, rest = bare.split("_", 1)
        return f"{{}}^{{0}}{bare[0]}_{{{rest.replace('_', ',')}}}{primes}"
    match = _VARIABLE.match(bare)
    if match is None:
        return bare + primes
    stem, rest = match.groups()
    return f"{_LATEX_STEMS.get(stem, stem)}_{{{rest.replace('_', ',')}}}{primes}"


def _latex_text(text: str) -> str:
    replace = {"{": r"\{", "}": r"\}", "_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#", "$": r"\$", "^": r"\^{}"}
    return "".join(replace.get(c, c) for c in text)


# ------------------------------------------------------------------ building


def _inline(x) -> bool:
    """A number, a symbol, or the negative of one: used as it is, never named."""
    if not x.args:
        return True
    return isinstance(x, se.Mul) and len(x.args) == 2 and x.args[0] == -1 and not x.args[1].args


class _Program:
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


def _location(program: _Program, i: int, T: se.Matrix, angle, section: str) -> tuple[se.Matrix, se.Matrix]:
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


def _components(quantity: str, matrix: se.Matrix) -> list:
    return [
        (f"{quantity}_{index}" if index else quantity, e) for index, e in zip(component_indices(matrix.shape), matrix)
    ]


@dataclass
class _Kinematics:
    R: list  # R[i] = named R(i-1,i), i = 1..n+1 (R[0] unused)
    r: list
    states: list  # named LinkState of {i}, i = 0..n+1
    R0: list  # named R(0,i)
    p0: list


def _kinematic_program(program: _Program, model: KinematicModel, gravity=None) -> _Kinematics:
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
    return _Kinematics(R=R_named, r=r_named, states=states, R0=R0, p0=p0)


def _reserved(model: KinematicModel) -> set:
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


def _finish(assignments: list, outputs: dict, reserved: set) -> tuple[list, dict]:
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


def _count(assignments: list, outputs: dict) -> Operations:
    total = Operations()
    for a in assignments:
        total = total + written_out_operations([a.expr])
    for rows in outputs.values():
        total = total + written_out_operations([e for _, e in rows])
    return total


def recursive_form(model: KinematicModel | DynamicModel, frame: int = 0, quantities=QUANTITIES) -> RecursiveForm:
    """The kinematic model of ``frame`` (0: the tool in ``{0}``) as its recursion;
    for a :class:`~kinerr.symbolic.DynamicModel`, its joint torques
    (:func:`recursive_dynamics`, with the symbol ``g``).

    Outputs as :func:`kinerr.display.derivation`: frame 0 the tool frame
    ``{n+1}`` in ``{0}`` (``0v = R(0,n+1) v_{n+1}``, ...), frame ``i`` its own
    ``w_i, v_i, wd_i, vd_i`` in ``{i}`` and its location ``r(0,i)``, ``R(0,i)``.
    Lengths mm, angles rad, velocities mm/s and rad/s.

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_model
    >>> form = recursive_form(derive_model(load_robot("fanuc-lr-mate-100ib")), quantities=["omega"])
    >>> [a.name for a in form.assignments][:4]
    ['C1', 'S1', 'C2', 'S2']
    >>> label, expr = form.outputs["omega"][2]
    >>> label, text_of(expr)
    ('omega_z', 'R0_4_32 w5y + R0_5_31 U5_1 + R0_5_33 U5_2')
    """
    if isinstance(model, DynamicModel):
        return recursive_dynamics(model)
    n = model.robot.n
    closed = frame_matrices(model, frame)  # checks the frame
    quantities = tuple(quantities)
    program = _Program(_reserved(model))
    kin = _kinematic_program(program, model)
    which = n + 1 if frame == 0 else frame
    R0, p0, state = kin.R0[which], kin.p0[which], kin.states[which]
    outputs = {}
    for q in quantities:
        if q == "position":
            value = p0
        elif q == "rotation":
            value = R0
        else:
            value = getattr(state, _STATE_FIELDS[q])
            if frame == 0:
                value = R0 * value
        outputs[q] = _components(q, value)
    assignments, outputs = _finish(program.assignments, outputs, _reserved(model))
    closed_ops = written_out_operations([e for q in quantities for e in closed[q]])
    return RecursiveForm(
        title=f"{model.robot.title} ({model.robot.name})",
        n=n,
        frame=frame,
        quantities=quantities,
        assignments=tuple(assignments),
        outputs=outputs,
        operations=_count(assignments, outputs),
        closed_operations=closed_ops,
        gravity="vd0 = [0, 0, g], g in mm/s^2 (prepared for Newton-Euler)" if model.gravity else None,
    )


def recursive_dynamics(model: DynamicModel, g=None) -> RecursiveForm:
    """The joint torques as the Newton-Euler recursion (docs/concepts.md#the-inverse-dynamic-model-newton-euler).

    Forward, link by link: the kinematic recursion with ``vd_0 = [0, 0, g]``,
    then ``F_i = m_i a_ci``, ``N_i = I_i wd_i + w_i x (I_i w_i)`` in ``{i}``
    (:func:`~kinerr.symbolic.body_wrench`, SI: ``vd_i`` times 1/1000);
    backward from the tool: ``f_i``, ``n_i`` in ``{i}``
    (:func:`~kinerr.symbolic.backward_step`), and ``tau_i`` with the drive
    terms ``Ia qdd + fv qd + fc sign(qd)``. N, N m; lengths inside in m.

    Parameters
    ----------
    model : DynamicModel
    g : SymEngine number, optional
        Gravity in mm/s^2 (the model's unit for ``g``) put in for the symbol ``g``.
    """
    kinematic = model.kinematic
    robot = model.robot
    n = robot.n
    s = kinematic.symbols
    program = _Program(_reserved(kinematic))
    kin = _kinematic_program(program, kinematic, gravity=g if g is not None else s.g)
    wrenches = []
    bodies = [joint.inertial for joint in robot.joints] + [robot.payload]
    for i, body in enumerate(bodies, start=1):
        state = kin.states[i]
        section = f"link {i}" if i <= n else f"tool {{{i}}}"
        wrench = body_wrench(body, LinkState(w=state.w, v=se.zeros(3, 1), wd=state.wd, vd=si_length(state.vd)))
        exprs = program.shared([*wrench.F, *wrench.N], f"U{i}_", section)
        wrenches.append(
            BodyWrench(
                F=program.vector(f"F{i}", exprs[0:3], section),
                N=program.vector(f"N{i}", exprs[3:6], section),
                c=wrench.c,
            )
        )
    tool = wrenches[n]
    section = f"backward, tool {{{n + 1}}}"
    f = program.vector(f"f{n + 1}", tool.F, section)
    m = program.vector(f"n{n + 1}", tool.N + skew_matrix(tool.c) * tool.F, section)
    forces, moments = [None] * (n + 1), [None] * (n + 1)
    for i in range(n, 0, -1):
        section = f"backward, link {i}"
        f_i, n_i = backward_step(wrenches[i - 1], kin.R[i + 1], si_length(kin.r[i + 1]), f, m)
        exprs = program.shared([*f_i, *n_i], f"U{i}_", section)
        f = program.vector(f"f{i}", exprs[0:3], section)
        m = program.vector(f"n{i}", exprs[3:6], section)
        forces[i], moments[i] = f, m
    rows = []
    for i, joint in enumerate(robot.joints, start=1):
        tau = joint_torque(joint.type, joint.axis, forces[i], moments[i])
        tau = tau + drive_torque(joint.drive, joint.type, s.qd[i - 1], s.qdd[i - 1])
        rows.append((f"tau_{i}", to_symengine(tau)))
    outputs = {"tau": rows}
    assignments, outputs = _finish(program.assignments, outputs, _reserved(kinematic))
    closed = list(model.tau)  # with the symbol g: the same operations
    gravity = "vd0 = [0, 0, g], g in mm/s^2" if g is None else f"vd0 = [0, 0, {g}] mm/s^2"
    return RecursiveForm(
        title=f"{robot.title} ({robot.name})",
        n=n,
        frame=0,
        quantities=("tau",),
        assignments=tuple(assignments),
        outputs=outputs,
        operations=_count(assignments, outputs),
        closed_operations=written_out_operations(closed),
        gravity=gravity,
    )


__all__ = [
    "Assignment",
    "Operations",
    "RecursiveForm",
    "latex_variable",
    "recursive_dynamics",
    "recursive_form",
    "written_out_operations",
]
