"""Layer 4, display: the equations in a form a person reads.

The exact trigonometric canonical form, the compact σ-form of the seed study
(repeated subexpressions named σ1, σ2, ...), printers for text, LaTeX and
MATLAB syntax, and derivation documents (text, LaTeX, Markdown, JSON, and
Jupyter's ``_repr_latex_``).

Imports: :mod:`kinerr.errors`, :mod:`kinerr.robot`, :mod:`kinerr.symbolic`,
:mod:`kinerr.numeric`.
"""

from .compact import CompactForm, compact_form
from .derivation import QUANTITY_INFO, Derivation, derivation, parse_quantities
from .printing import latex_of, matlab_of, text_of

__all__ = [
    "QUANTITY_INFO",
    "CompactForm",
    "Derivation",
    "compact_form",
    "derivation",
    "latex_of",
    "matlab_of",
    "parse_quantities",
    "text_of",
]
