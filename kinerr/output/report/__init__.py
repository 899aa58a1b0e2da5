"""One self-contained HTML report of a robot's error analysis.

:func:`~kinerr.output.report.compute.make_report` computes everything a report
shows (the example's nominal, real and delta; the first-order sensitivity
ranking; the Monte Carlo tolerance statistics; a picture of the robot at the
example, nominal and real (:mod:`kinerr.output.robot_figure`); a map of
``|delta position|`` over two joints' ranges
(:func:`kinerr.analysis.error_map.error_map`); a trajectory with its plots; for
a robot with inertial data, the joint torques nominal, real and delta at the
example and along the trajectory; optionally a calibration result,
:mod:`kinerr.output.calibration_report`);
:func:`~kinerr.output.report.page.report_html` turns it into one HTML file that
needs no network to view: the equations are MathML (SymPy's presentation
printer, rendered natively by browsers), the plots are PNG images embedded as
``data:`` URIs, the style sheet is inline. The only script is the interactive
3D view of the robot (plotly.js, inline once, with a static PNG of the same
picture beside it); ``interactive=False`` writes a page without any script.

The page opens on a one-screen summary (:mod:`~kinerr.output.report.summary_section`),
then the example's table or, with a calibration, the calibrated chain (a DH
robot's DH table: nominal, identified error, calibrated value) and the
calibration section. The equations are MathML Core (``<math>`` in the MathML
namespace, ``<msub>``, ``<mfrac>``; laid out natively by current Chromium and
Firefox), collapsed behind ``<details>``: by default the recursive form, link
by link (:mod:`kinerr.display.recursive`, fast); on request the base-frame
position, rotation, v, w, vd, wd of the tool in the compact sigma form of
:mod:`kinerr.display.compact` (docs/concepts.md#the-compact-sigma-form; slow
for 6-joint robots) or in full (:mod:`~kinerr.output.report.equations`).
:mod:`~kinerr.output.report.pdf` prints the page to PDF with headless Chromium.

Modules, lowest first: :mod:`~kinerr.output.report.content` (what a report
holds), :mod:`~kinerr.output.report.compute` (computing it),
:mod:`~kinerr.output.report.markup` (HTML helpers), one module per section
(:mod:`~kinerr.output.report.summary_section`, :mod:`~kinerr.output.report.robot_section`,
:mod:`~kinerr.output.report.equations`,
:mod:`~kinerr.output.report.recursive_section`,
:mod:`~kinerr.output.report.example_sections`,
:mod:`~kinerr.output.report.analysis_sections`,
:mod:`~kinerr.output.report.dynamics_section`,
:mod:`~kinerr.output.report.calibration_section`, with the calibrated chain of
:mod:`~kinerr.output.report.calibration_chain`) and
:mod:`~kinerr.output.report.page` (the page) and :mod:`~kinerr.output.report.pdf` (the PDF).
"""

from .analysis_sections import RANKING_ROWS
from .compute import make_report
from .content import Equation, Report, model_equations
from .equations import MAX_FULL_CHARACTERS
from .page import report_html

__all__ = ["MAX_FULL_CHARACTERS", "RANKING_ROWS", "Equation", "Report", "make_report", "model_equations", "report_html"]
