"""``kinerr analyze``: nominal, real and delta at one configuration."""

from __future__ import annotations

from dataclasses import replace

from kinerr.limits import require_finite
from kinerr.numeric import analyze
from kinerr.output import analysis_table, check_workspace_path, save_workspace
from kinerr.symbolic import derive_model

from ._analysis_args import add_configuration_arguments, inputs_from_args
from ._common import add_quiet_argument, add_robot_argument, print_json, robot_from_args, wrote


def register(sub) -> None:
    parser = sub.add_parser(
        "analyze",
        help="nominal, real and delta of the end effector",
        description="Evaluate the model for the nominal geometry (errors 0) "
        "and the real one; delta = nominal - real. Defaults: the robot's example.",
    )
    add_robot_argument(parser)
    add_configuration_arguments(parser)
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.add_argument("--save", metavar="FILE", help="also save the workspace to FILE (.json or .mat)")
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    if args.save is not None:
        check_workspace_path(args.save)  # before any work
    robot = robot_from_args(args)
    inputs = inputs_from_args(robot, args)
    compliance = None
    if robot.compliance:  # the file's [compliance]: dq += c tau + s q (the calibration stack, loaded only then)
        from ._compliance_args import robot_compliance_dq

        compliance = robot_compliance_dq(robot, inputs.q, inputs.dq)
    if compliance is not None:
        inputs = replace(inputs, dq=compliance[0])
    model = derive_model(robot, gravity=args.gravity)
    result = analyze(model, inputs)
    require_finite(result.to_dict(), "the analysis")  # before anything is printed or saved
    if args.save is not None:
        save_workspace(args.save, model, result)
    if args.format == "json":
        d = result.to_dict()
        print_json(
            {
                "robot": d["robot"],
                "units": d["units"],
                "inputs": d["inputs"],
                "nominal": d["nominal"],
                "real": d["real"],
                "delta": d["delta"],
            }
            | ({} if compliance is None else {"compliance": _compliance_dict(robot, compliance)})
        )
    else:
        print(analysis_table(result, f"{robot.title} ({robot.name})"))
        if compliance is not None:
            print(_compliance_line(robot, compliance))
    if args.save is not None:
        wrote(args, args.save, "workspace: the model and this analysis")
    return 0


def _compliance_dict(robot, compliance) -> dict:
    effective, tau = compliance
    return {
        "values": dict(robot.compliance),
        "dq_effective": list(effective),
        "static_torques": None if tau is None else [float(v) for v in tau],
    }


def _compliance_line(robot, compliance) -> str:
    effective, tau = compliance
    values = ", ".join(f"{k} = {v:g}" for k, v in robot.compliance)
    torques = "" if tau is None else f"; static torques tau(q) = [{', '.join(f'{v:.6g}' for v in tau)}] N m"
    return (
        f"joint compliance of the robot file ({values}; c in deg/(N m)): the real joints at q + dq_eff, "
        f"dq_eff = dq + c tau(q) + s q = [{', '.join(f'{v:.6g}' for v in effective)}] (deg or mm){torques}"
    )
