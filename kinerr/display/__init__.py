"""Layer 4, display: the equations in a form a person reads.

The exact trigonometric canonical form, the compact σ-form of the seed study
(repeated subexpressions named σ1, σ2, ...), the recursive form (the
recursion itself, link by link, with its operation counts), printers for
text, LaTeX and MATLAB syntax, and derivation documents (text, LaTeX,
Markdown, JSON, and Jupyter's ``_repr_latex_``).

Imports: :mod:`kinerr.errors`, :mod:`kinerr.robot`, :mod:`kinerr.symbolic`,
:mod:`kinerr.numeric`.
"""

from .compact import CompactForm, compact_form
from .derivation import QUANTITY_INFO, TORQUES, Derivation, derivation, parse_quantities, torque_derivation
from .printing import MAX_PRINTED_TREE_SIZE, latex_of, matlab_of, printed_size_note, require_printable, text_of
from .recursive import Assignment, Operations, RecursiveForm, recursive_dynamics, recursive_form, written_out_operations

__all__ = [
    "MAX_PRINTED_TREE_SIZE",
    "QUANTITY_INFO",
    "TORQUES",
    "Assignment",
    "CompactForm",
    "Derivation",
    "Operations",
    "RecursiveForm",
    "compact_form",
    "derivation",
    "latex_of",
    "matlab_of",
    "parse_quantities",
    "printed_size_note",
    "recursive_dynamics",
    "recursive_form",
    "require_printable",
    "text_of",
    "torque_derivation",
    "written_out_operations",
]
