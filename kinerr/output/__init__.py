"""Layer 6, outputs: what kinerr writes for people and other programs.

Atomic file writes, workspaces (JSON and MATLAB ``.mat``), generated code
(Python, C, MATLAB), URDF export, the HTML report, plots (matplotlib, Agg)
and the text tables the commands print.

Imports: every layer below (:mod:`kinerr.errors` up to :mod:`kinerr.analysis`).
Matplotlib is imported only where a plot is made (:mod:`kinerr.output.plots`).
"""

from .analysis_tables import (
    sensitivity_table,
    tolerance_table,
    torque_sensitivity_table,
    torque_tolerance_table,
    trajectory_table,
)
from .codegen import (
    DYNAMICS_OUTPUTS,
    LANGUAGES,
    dynamics_program,
    function_name,
    generate,
    generate_c_header,
    generate_dynamics,
    generate_dynamics_c_header,
    operation_count,
    program,
    render_dynamics,
)
from .dynamics_table import dynamics_table, dynamics_text
from .dynamics_workspace import check_dynamics_path, dynamics_dict, dynamics_json, load_dynamics, save_dynamics
from .files import check_destination, check_destinations, write_atomically, write_files_atomically
from .matfile import matlab_text
from .report import make_report, report_html
from .tables import analysis_table, derivation_text, robots_table
from .urdf import fixed_locations, urdf_from_robot
from .workspace import (
    Workspace,
    analysis_from_dict,
    check_workspace_path,
    frame0_strings,
    load_workspace,
    save_workspace,
)

__all__ = [
    "DYNAMICS_OUTPUTS",
    "LANGUAGES",
    "Workspace",
    "analysis_from_dict",
    "analysis_table",
    "check_destination",
    "check_destinations",
    "check_dynamics_path",
    "check_workspace_path",
    "derivation_text",
    "dynamics_dict",
    "dynamics_json",
    "dynamics_program",
    "dynamics_table",
    "dynamics_text",
    "fixed_locations",
    "frame0_strings",
    "function_name",
    "generate",
    "generate_c_header",
    "generate_dynamics",
    "generate_dynamics_c_header",
    "load_dynamics",
    "load_workspace",
    "make_report",
    "matlab_text",
    "operation_count",
    "program",
    "render_dynamics",
    "report_html",
    "robots_table",
    "save_dynamics",
    "save_workspace",
    "sensitivity_table",
    "tolerance_table",
    "torque_sensitivity_table",
    "torque_tolerance_table",
    "trajectory_table",
    "urdf_from_robot",
    "write_atomically",
    "write_files_atomically",
]
