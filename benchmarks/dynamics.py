"""kinerr's joint torques, measured against their peers in one run on one machine.

    python benchmarks/dynamics.py [--quick] [--json FILE] [--robots NAME,...]

a. derive: the PUMA 560's model with its robot file's "dh" error model and its
   torques (``derive_model(robot, gravity=True)`` then ``derive_dynamics``),
   warm (repeated in one process): the median.
b. operations: multiplications and additions (``sympy.count_ops``, visual: MUL
   and DIV, ADD and SUB; everything else, NEG, POW, SIN, COS, SIGN, as
   "other") after common-subexpression elimination, of kinerr's generated C
   for the nominal and the real torques together (``kinerr codegen
   --dynamics``; the interface unit conversions and the n subtractions of
   tau_delta not counted), of kinerr's nominal torques alone (the same
   torques with every error 0, SymEngine ``cse``), and of a plain SymPy
   transcription of the textbook standard-DH Newton-Euler recursion for the
   nominal PUMA (:func:`naive_puma_torques`: SymPy matrices, ``sympy.cse``).
   For scale only, from the literature: SymPyBotics reports about 345
   multiplications and 344 additions for the nominal PUMA in Craig's modified
   DH form (not measured here, and with different inputs).
c. evaluation of the nominal and the real torques of N configurations (q, qd,
   qdd per configuration; errors, parameters, gravity fixed): kinerr's compiled
   evaluator (:class:`kinerr.numeric.DynamicsEvaluator`, one batched call on
   the 2N argument rows, then the drive terms in NumPy: per configuration),
   and ``batch_torques`` on the same configurations (its torque kernel, compiled
   before timing: nominal, real and delta, drive terms included, one pass);
   the generated C compiled ``-O2`` and looped over the configurations in C
   (the C reference, benchmarks/c_reference.py); and Pinocchio's ``rnea``
   called from Python, twice per configuration (the nominal and the real
   model, built as tests/helpers/dynamics_oracle.py builds them, rotor inertias as
   armature), plus the friction in NumPy. Before timing, the three are checked
   against each other on a few configurations (the largest difference is printed).

Every figure is a median over repeated runs, with its spread (min and max).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import symengine as se
import sympy

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

import c_reference
from run import machine, summary, timed

from kinerr.numeric import DynamicsEvaluator, Inputs, analyze_dynamics, batch_torques, error_symbols
from kinerr.output.codegen import dynamics_program, operation_count
from kinerr.robot import JointType, load_robot, to_sympy
from kinerr.symbolic import derive_dynamics, derive_model
from kinerr.symbolic.cse import substitute_together

DEFAULT_ROBOTS = ("puma-560", "ur5", "franka-panda")
TARGETS = {"puma_derive_warm_s": 0.100, "eval_vs_c": 1.5, "eval_vs_pinocchio": 10.0}
LITERATURE_SYMPYBOTICS_PUMA = {"mul": 345, "add": 344}
G = 9.80665  # m/s^2


def robot_data(name: str) -> dict:
    return tomllib.loads(resources.files("kinerr.robot.builtin").joinpath(f"{name}.toml").read_text())


# ---------------------------------------------------------------- b. operations


def op_counts(expressions) -> dict:
    """``sympy.count_ops(visual=True)`` of SymPy expressions, summed: mul (MUL, DIV),
    add (ADD, SUB), other (the rest)."""
    counts = {"mul": 0, "add": 0, "other": 0}
    for expr in expressions:
        visual = sympy.count_ops(expr, visual=True)
        if visual == 0:
            continue
        for term in sympy.Add.make_args(visual):
            coefficient, symbol = term.as_coeff_Mul()
            kind = str(symbol)
            key = "mul" if kind in ("MUL", "DIV") else "add" if kind in ("ADD", "SUB") else "other"
            counts[key] += int(coefficient)
    counts["total"] = counts["mul"] + counts["add"] + counts["other"]
    return counts


def program_counts(prog) -> dict:
    """:func:`op_counts` of a generated program's temporaries and outputs (what its C computes)."""
    exprs = [to_sympy(e) for _, e in prog.temporaries] + [to_sympy(e) for v in prog.outputs.values() for e in v]
    return op_counts(exprs)


def nominal_counts(model) -> dict:
    """The nominal torques alone (every error 0), SymEngine ``cse``, counted as above."""
    zero = {e.symbol: se.Integer(0) for e in error_symbols(model.kinematic)}
    replacements, reduced = se.cse(substitute_together(list(model.tau), zero))
    return op_counts([to_sympy(e) for _, e in replacements] + [to_sympy(e) for e in reduced])


def _cell(value, symbols: dict):
    """A DH cell: a number, or the name of a parameter (the PUMA's cells are one or the other)."""
    if isinstance(value, str):
        return symbols[value]
    return sympy.Rational(str(value))


def naive_puma_torques():
    """The nominal PUMA 560's joint torques by the textbook standard-DH Newton-Euler
    recursion (Luh, Walker and Paul), in SymPy matrices, from the robot file's DH
    table and inertial data (each link's in its DH link frame), SI inside.

    Returns (taus, q, qd, qdd, params, g): tau_i in N m, symbols q_i (rad) ...,
    the parameter symbols (mm) and g (m/s^2). The drive terms Ia qdd + fv qd
    (fc is 0 for the PUMA) use kinerr's values of Ia and fv (the file writes
    them as formulas)."""
    data = robot_data("puma-560")
    robot = load_robot("puma-560")
    rows = data["dh"]
    n = len(rows)
    q = sympy.symbols(f"q1:{n + 1}")
    qd = sympy.symbols(f"qd1:{n + 1}")
    qdd = sympy.symbols(f"qdd1:{n + 1}")
    params = {name: sympy.Symbol(name) for name in data["parameters"]}
    g = sympy.Symbol("g")
    mm = sympy.Rational(1, 1000)
    deg = sympy.pi / 180
    z = sympy.Matrix([0, 0, 1])

    def rot(theta, alpha):  # {i-1} -> {i}: Rot(z, theta) Rot(x, alpha)
        ct, st, ca, sa = sympy.cos(theta), sympy.sin(theta), sympy.cos(alpha), sympy.sin(alpha)
        return sympy.Matrix([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0, sa, ca]])

    R, p, mass, com, inertia = [], [], [], [], []
    for i, row in enumerate(rows):
        theta = q[i] + _cell(row["theta"], params) * deg
        d, a, alpha = _cell(row["d"], params) * mm, _cell(row["a"], params) * mm, _cell(row["alpha"], params) * deg
        R.append(rot(theta, alpha))
        p.append(sympy.Matrix([a, d * sympy.sin(alpha), d * sympy.cos(alpha)]))  # origin of {i} in {i}
        body = row.get("inertial", {})
        mass.append(sympy.Rational(str(body.get("mass", 0))))
        com.append(sympy.Matrix([sympy.Rational(str(c)) * mm for c in body.get("com", [0, 0, 0])]))
        ixx, iyy, izz, ixy, ixz, iyz = (sympy.Rational(str(c)) for c in body.get("inertia", [0] * 6))
        inertia.append(sympy.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    w, wd, vd = sympy.zeros(3, 1), sympy.zeros(3, 1), sympy.Matrix([0, 0, g])
    F, N = [], []
    for i in range(n):
        Rt = R[i].T
        w_new = Rt * (w + z * qd[i])
        wd = Rt * (wd + z * qdd[i] + w.cross(z * qd[i]))
        w = w_new
        vd = wd.cross(p[i]) + w.cross(w.cross(p[i])) + Rt * vd
        a_c = wd.cross(com[i]) + w.cross(w.cross(com[i])) + vd
        F.append(mass[i] * a_c)
        N.append(inertia[i] * wd + w.cross(inertia[i] * w))
    f, m = sympy.zeros(3, 1), sympy.zeros(3, 1)
    taus = [None] * n
    for i in reversed(range(n)):
        if i + 1 < n:
            Rn = R[i + 1]
            m = Rn * (m + (Rn.T * p[i]).cross(f))
            f = Rn * f
        else:
            m, f = sympy.zeros(3, 1), sympy.zeros(3, 1)
        m = m + (p[i] + com[i]).cross(F[i]) + N[i]
        f = f + F[i]
        drive = robot.joints[i].drive
        rigid = (m.T * (R[i].T * z))[0]
        taus[i] = (
            rigid
            + sympy.Rational(str(drive.Ia)) * qdd[i]
            + sympy.Rational(str(drive.fv)) * qd[i]
            + sympy.Rational(str(drive.fc)) * sympy.sign(qd[i])
        )
    return taus, q, qd, qdd, list(params.values()), g


def bench_operations(quick: bool) -> dict:
    start = time.perf_counter()
    taus, q, qd, qdd, params, g = naive_puma_torques()
    build_s = time.perf_counter() - start
    start = time.perf_counter()
    replacements, reduced = sympy.cse(taus)
    cse_s = time.perf_counter() - start
    naive = op_counts([e for _, e in replacements] + list(reduced))
    # the transcription gives kinerr's nominal torques (a check of both)
    robot = load_robot("puma-560")
    model = derive_dynamics(robot)
    rng = np.random.default_rng(4)
    worst = 0.0
    function = sympy.lambdify([*q, *qd, *qdd, *params, g], taus, "math")
    for _ in range(3):
        qv, qdv, qddv = (rng.uniform(-180, 180, robot.n) for _ in range(3))
        inputs = Inputs(
            q=tuple(qv),
            qd=tuple(qdv),
            qdd=tuple(qddv),
            dq=(0.0,) * robot.n,
            parameters=robot.parameters,
            errors=tuple((e, 0.0) for e in robot.error_names),
        )
        expected = analyze_dynamics(model, inputs).nominal["tau"]
        got = np.array(
            function(*np.radians(qv), *np.radians(qdv), *np.radians(qddv), *[v for _, v in robot.parameters], G)
        )
        worst = max(worst, float(np.max(np.abs(got - expected)) / np.max(np.abs(expected))))
    assert worst < 1e-9, f"the SymPy transcription disagrees with kinerr: {worst}"
    return {
        "naive_sympy": naive,
        "naive_build_s": build_s,
        "naive_cse_s": cse_s,
        "naive_vs_kinerr_nominal_max_relative_difference": worst,
        "literature_sympybotics_puma_mdh": dict(LITERATURE_SYMPYBOTICS_PUMA),
    }


# ---------------------------------------------------------------- c. evaluation


def pinocchio_models(robot, data: dict, errors: dict):
    """The nominal and the real Pinocchio models (SI), built as
    tests/helpers/dynamics_oracle.py builds them: numeric placements with the robot's
    errors, mass properties from the robot-file data (a standard DH row's
    converted from its link frame), rotor inertias as armature."""
    import pinocchio as pin
    from helpers.chain_oracle import numeric_placements
    from helpers.dynamics_oracle import MM, _body, _value, chain_rows
    from helpers.oracles import rodrigues

    parameters = dict(robot.parameters)
    key, rows = chain_rows(data)
    out = []
    for errs in (dict.fromkeys(errors, 0.0), errors):
        model = pin.Model()
        model.gravity = pin.Motion(np.array([0.0, 0.0, -G]), np.zeros(3))
        parent, armature = 0, []
        for i, (joint, T, row) in enumerate(zip(robot.joints, numeric_placements(robot, parameters, errs), rows)):
            axis = np.array([float(c) for c in joint.axis])
            revolute = joint.type is JointType.REVOLUTE
            jmodel = pin.JointModelRevoluteUnaligned(axis) if revolute else pin.JointModelPrismaticUnaligned(axis)
            parent = model.addJoint(parent, jmodel, pin.SE3(T[:3, :3], T[:3, 3] * MM), f"joint{i + 1}")
            table = row.get("inertial", {})
            if "mass" in table:
                R = p = None
                if key == "dh":
                    alpha = math.radians(_value(row["alpha"], parameters))
                    R, p = rodrigues((1, 0, 0), alpha), np.array([_value(row["a"], parameters), 0.0, 0.0])
                model.appendBodyToJoint(parent, _body(table, parameters, R, p), pin.SE3.Identity())
            armature.append(float(joint.drive.Ia))
        model.armature = np.array(armature)
        out.append(model)
    return out


def pinocchio_loop(models, q, qd, qdd, dq, fv, fc):
    """What a numeric user writes: per configuration, rnea of the nominal and
    of the real model (joint errors added to q), plus friction. Inputs in rad."""
    import pinocchio as pin

    nominal, real = models
    d_nominal, d_real = nominal.createData(), real.createData()
    out = np.empty((q.shape[0], 2, q.shape[1]))
    for k in range(q.shape[0]):
        friction = fv * qd[k] + fc * np.sign(qd[k])
        out[k, 0] = pin.rnea(nominal, d_nominal, q[k], qd[k], qdd[k]) + friction
        out[k, 1] = pin.rnea(real, d_real, q[k] + dq, qd[k], qdd[k]) + friction
    return out


def kinerr_torques(evaluator: DynamicsEvaluator, rows: np.ndarray, qd_si: np.ndarray, qdd_si: np.ndarray):
    """tau nominal and real of N configurations from the 2N argument rows
    (nominal rows first) and the joint rates in SI, (2N, n) each: one batched
    call, then the drive terms ``Ia qdd + fv qd + fc sign(qd)``."""
    rigid, Ia, fv, fc = evaluator.evaluate(rows)
    tau = rigid + Ia * qdd_si + fv * qd_si + fc * np.sign(qd_si)
    half = rows.shape[0] // 2
    return tau[:half], tau[half:]


def interleaved(functions: dict, repeats: dict) -> dict:
    """Each function timed in turn, round after round (so that a change in the
    machine's load falls on all of them): ``{name: [seconds, ...]}``."""
    out = {name: [] for name in functions}
    for round_ in range(max(repeats.values())):
        for name, function in functions.items():
            if round_ < repeats[name]:
                out[name] += timed(function, 1)
    return out


def bench_evaluation(name: str, quick: bool) -> dict:
    repeats = 3 if quick else 7
    n_eval = 2_000 if quick else 100_000
    n_pin = 200 if quick else 5_000
    robot = load_robot(name)
    model = derive_dynamics(robot)
    prog = dynamics_program(model)
    evaluator = DynamicsEvaluator(model)
    rng = np.random.default_rng(0)
    n = robot.n
    errors = error_symbols(model.kinematic)
    q = rng.uniform(-120, 120, (n_eval, n))
    qd = rng.uniform(-200, 200, (n_eval, n))
    qdd = rng.uniform(-500, 500, (n_eval, n))
    error_values = rng.uniform(-0.2, 0.2, len(errors))
    params = np.array([v for _, v in robot.parameters])
    # kinerr: the evaluator's argument rows, nominal (errors 0) then real
    real_rows = evaluator.evaluator.arguments(q, qd, qdd, error_values, params, G * 1000.0)
    nominal_rows = real_rows.copy()
    nominal_rows[:, evaluator.evaluator.error_columns] = 0.0
    rows = np.ascontiguousarray(np.vstack([nominal_rows, real_rows]))
    qd_si, qdd_si = qd * evaluator.si_scale, qdd * evaluator.si_scale
    qd_rows, qdd_rows = np.vstack([qd_si, qd_si]), np.vstack([qdd_si, qdd_si])  # inputs of both halves
    # the C reference: the generated function's arguments, interface units
    cref = c_reference.DynamicsCReference(prog)
    c_rows = np.ascontiguousarray(
        np.hstack(
            [
                q,
                qd,
                qdd,
                np.broadcast_to(params, (n_eval, len(params))),
                np.broadcast_to(error_values, (n_eval, len(errors))),
                np.full((n_eval, 1), G),
            ]
        )
    )
    c_out = np.empty((n_eval, 3 * n))
    # Pinocchio
    by_name = {e.name: float(v) for e, v in zip(errors[n:], error_values[n:])}
    pin_models = pinocchio_models(robot, robot_data(name), by_name)
    scale = evaluator.si_scale
    dq = error_values[:n] * scale
    fv = np.array([float(j.drive.fv) for j in robot.joints])
    fc = np.array([float(j.drive.fc) for j in robot.joints])

    # -- the same numbers
    check = 5
    k_nominal, k_real = kinerr_torques(evaluator, rows, qd_rows, qdd_rows)
    cref(c_rows, c_out)
    pin_out = pinocchio_loop(pin_models, q[:check] * scale, qd_si[:check], qdd_si[:check], dq, fv, fc)
    tau_scale = float(np.abs(k_real[:check]).max())
    differences = {
        "c_reference_vs_kinerr": max(
            float(np.abs(c_out[:, :n] - k_nominal).max()), float(np.abs(c_out[:, n : 2 * n] - k_real).max())
        ),
        "pinocchio_vs_kinerr": max(
            float(np.abs(pin_out[:, 0] - k_nominal[:check]).max()), float(np.abs(pin_out[:, 1] - k_real[:check]).max())
        ),
        "tau_scale": tau_scale,
    }
    assert differences["c_reference_vs_kinerr"] <= 1e-10 * float(np.abs(k_real).max()), differences
    assert differences["pinocchio_vs_kinerr"] <= 1e-8 * tau_scale, differences

    # -- timing
    llvm = None
    if evaluator.evaluator.backend != "llvm" and getattr(se, "have_llvm", False):
        # the default chose the NumPy route by the size of the outputs written as trees
        llvm = DynamicsEvaluator(model, backend="llvm")
        forced_nominal, forced_real = kinerr_torques(llvm, rows, qd_rows, qdd_rows)
        difference = max(float(np.abs(forced_nominal - k_nominal).max()), float(np.abs(forced_real - k_real).max()))
        assert difference <= 1e-10 * float(np.abs(k_real).max()), difference
    # batch_torques: the user's call (its torque kernel compiled now: drive terms, nominal pass
    # and delta in one pass, written into the result), on the same configurations
    lazy = getattr(evaluator, "lazy", None)
    if lazy is not None:
        lazy.get()

    def batch():
        return batch_torques(evaluator, q, qd, qdd, error_values, params, g=G * 1000.0)

    result = batch()
    difference = max(float(np.abs(result.nominal - k_nominal).max()), float(np.abs(result.real - k_real).max()))
    assert difference <= 1e-10 * float(np.abs(k_real).max()), difference
    del result
    contenders = {
        "kinerr": lambda: kinerr_torques(evaluator, rows, qd_rows, qdd_rows),
        "kinerr_batch_torques": batch,
        "c_reference": lambda: cref(c_rows, c_out),
        "pinocchio": lambda: pinocchio_loop(pin_models, q[:n_pin] * scale, qd_si[:n_pin], qdd_si[:n_pin], dq, fv, fc),
    }
    counts = {"kinerr": repeats, "kinerr_batch_torques": repeats, "c_reference": repeats}
    counts["pinocchio"] = max(1, repeats // 2)
    if llvm is not None:
        contenders["kinerr_llvm_forced"] = lambda: kinerr_torques(llvm, rows, qd_rows, qdd_rows)
        counts["kinerr_llvm_forced"] = repeats
    times = interleaved(contenders, counts)
    kinerr_s, c_s, pin_s = times["kinerr"], times["c_reference"], times["pinocchio"]
    forced = times.get("kinerr_llvm_forced")
    per, per_pin = 1e9 / n_eval, 1e9 / n_pin
    ns = {
        "kinerr": statistics.median(kinerr_s) * per,
        "kinerr_batch_torques": statistics.median(times["kinerr_batch_torques"]) * per,
        "c_reference": statistics.median(c_s) * per,
        "pinocchio": statistics.median(pin_s) * per_pin,
    }
    if forced is not None:
        ns["kinerr_llvm_forced"] = statistics.median(forced) * per
    spread = {
        "kinerr": {k: v * per for k, v in summary(kinerr_s).items() if k != "runs"},
        "c_reference": {k: v * per for k, v in summary(c_s).items() if k != "runs"},
        "pinocchio": {k: v * per_pin for k, v in summary(pin_s).items() if k != "runs"},
    }
    return {
        "title": robot.title,
        "joints": n,
        "error_model": robot.error_model,
        "error_symbols": len(errors),
        "backend": evaluator.evaluator.backend,
        "n_configs": {"kinerr": n_eval, "c_reference": n_eval, "pinocchio": n_pin},
        "max_abs_difference_nm": differences,
        "eval_ns_per_config": ns,
        "eval_spread_ns_per_config": spread,
        "ops": {
            "generated_c_nominal_and_real": program_counts(prog),
            "generated_c_operation_count": operation_count(prog),
            "kinerr_nominal_only": nominal_counts(model),
        },
        "ratios": {
            "kinerr/c_reference": ns["kinerr"] / ns["c_reference"],
            "pinocchio/kinerr": ns["pinocchio"] / ns["kinerr"],
        },
    }


# ---------------------------------------------------------------- a. derivation


def bench_derivation(quick: bool) -> dict:
    robot = load_robot("puma-560")
    samples = timed(lambda: derive_dynamics(robot, derive_model(robot, gravity=True)), 5 if quick else 21)
    return {"robot": "puma-560", "error_model": robot.error_model, "warm_s": summary(samples)}


def targets(report: dict) -> list:
    out = []
    warm = report["derive"]["warm_s"]["median"]
    out.append(
        (
            "PUMA 560 torques derived (dh errors) in <= 100 ms warm",
            warm <= TARGETS["puma_derive_warm_s"],
            f"{warm * 1e3:.2f} ms",
        )
    )
    for name, row in report["robots"].items():
        r = row["ratios"]["kinerr/c_reference"]
        out.append((f"{name}: evaluation <= 1.5 x the C reference", r <= TARGETS["eval_vs_c"], f"{r:.2f} x"))
        r = row["ratios"]["pinocchio/kinerr"]
        out.append(
            (
                f"{name}: evaluation >= 10 x faster than the Pinocchio loop",
                r >= TARGETS["eval_vs_pinocchio"],
                f"{r:.1f} x faster",
            )
        )
    return out


def _range(spread: dict) -> str:
    return f"{spread['min']:.1f}..{spread['max']:.1f}"


def _ops(c: dict) -> str:
    return f"{c['mul']:6d} mul {c['add']:6d} add {c['other']:5d} other"


def print_report(report: dict) -> None:
    m = report["machine"]
    print(f"kinerr dynamics benchmark: {m['cpu']}, {m['cores']} cores, Python {m['python']}, LLVM {m['llvm']}")
    print(
        f"{m['date']}; numpy {m['numpy']}, sympy {m['sympy']}, symengine {m['symengine']}, pinocchio {m['pinocchio']}"
    )
    print("medians (min..max) over repeated runs" + ("; QUICK MODE, small N" if report["quick"] else ""))
    d = report["derive"]["warm_s"]
    print(
        f"\na. derive_model + derive_dynamics, PUMA 560 ({report['derive']['error_model']} errors), warm: "
        f"{d['median'] * 1e3:.2f} ms ({d['min'] * 1e3:.2f}..{d['max'] * 1e3:.2f}, {d['runs']} runs)"
    )
    ops = report["operations"]
    print("\nb. operations after common-subexpression elimination (sympy.count_ops)")
    for name, row in report["robots"].items():
        o = row["ops"]
        print(
            f"  {name:13s} generated C, nominal + real  {_ops(o['generated_c_nominal_and_real'])}"
            f"  ({o['generated_c_operation_count']} in the C file's own count)"
        )
        print(f"  {'':13s} kinerr nominal only         {_ops(o['kinerr_nominal_only'])}")
    print(
        f"  {'puma-560':13s} plain SymPy Newton-Euler, nominal {_ops(ops['naive_sympy'])}"
        f"  (built {ops['naive_build_s']:.2f} s, sympy.cse {ops['naive_cse_s']:.2f} s; "
        f"agrees with kinerr to {ops['naive_vs_kinerr_nominal_max_relative_difference']:.1e})"
    )
    lit = ops["literature_sympybotics_puma_mdh"]
    print(
        f"  literature: SymPyBotics, nominal PUMA (Craig's MDH): about {lit['mul']} mul, "
        f"{lit['add']} add (not measured here)"
    )
    print("\nc. evaluation, nominal + real tau, ns per configuration")
    for name, row in report["robots"].items():
        e, s, k, dif = (
            row["eval_ns_per_config"],
            row["eval_spread_ns_per_config"],
            row["n_configs"],
            row["max_abs_difference_nm"],
        )
        print(
            f"  {name:13s} kinerr ({row['backend']}) {e['kinerr']:8.1f} ({_range(s['kinerr'])})"
            f"   C reference -O2 {e['c_reference']:8.1f} ({_range(s['c_reference'])})"
            f"   Pinocchio rnea x2 loop {e['pinocchio']:8.1f} ({_range(s['pinocchio'])})"
        )
        if "kinerr_batch_torques" in e:
            print(
                f"  {'':13s} batch_torques (torque kernel, drive terms and delta included, threads as "
                f"KINERR_THREADS): {e['kinerr_batch_torques']:.1f} "
                f"({e['kinerr_batch_torques'] / e['c_reference']:.2f} x the C reference)"
            )
        if "kinerr_llvm_forced" in e:
            print(
                f"  {'':13s} kinerr with backend='llvm' forced: {e['kinerr_llvm_forced']:.1f} "
                f"({e['kinerr_llvm_forced'] / e['c_reference']:.2f} x the C reference)"
            )
        print(
            f"  {'':13s} N = {k['kinerr']:,} ({k['pinocchio']:,} for Pinocchio); max |difference| against "
            f"kinerr, N m: C {dif['c_reference_vs_kinerr']:.1e}, Pinocchio {dif['pinocchio_vs_kinerr']:.1e} "
            f"(|tau| up to {dif['tau_scale']:.3g})"
        )
    print("\ntargets")
    for label, ok, value in report["targets"]:
        print(f"  {'met   ' if ok else 'MISSED'}  {label}: {value}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small N and few repeats")
    parser.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    parser.add_argument(
        "--robots", default=",".join(DEFAULT_ROBOTS), help="comma-separated built-in robots for b and c"
    )
    args = parser.parse_args(argv)
    report = {"machine": machine(), "quick": args.quick}
    report["derive"] = bench_derivation(args.quick)
    report["operations"] = bench_operations(args.quick)
    report["robots"] = {name: bench_evaluation(name, args.quick) for name in args.robots.split(",")}
    report["targets"] = [list(t) for t in targets(report)]
    print_report(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
