"""The peer baseline: a plain SymPy transcription of the seed study's script.

The study built each location matrix, multiplied them, ran the velocity and
acceleration recursion with ``skew`` matrices, and evaluated by substitution;
its SymPy transcription here does exactly that in SymPy, then ``sympy.cse``
and ``sympy.lambdify`` (NumPy) to evaluate. It starts from the same location
matrices ``T(i-1,i)`` as kinerr (converted to SymPy), so the two do the same
symbolic work: the chain products, the recursion, the change to frame {0}.
"""

from __future__ import annotations

import sympy

from kinerr.robot import to_sympy


def skew(w):
    return sympy.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def derive(T_parent, joints, qd, qdd, gravity=None):
    """Return the base-frame outputs [position, rotation, v, omega, v_dot, omega_dot]
    as a flat list of SymPy expressions (row by row), following docs/concepts.md#the-direct-kinematic-model.

    ``T_parent``: SymPy 4x4 matrices T(i-1,i), i = 1..n+1; ``joints``: per joint
    (is_revolute, axis) ; ``qd``, ``qdd``: SymPy symbols."""
    w = sympy.zeros(3, 1)
    v = sympy.zeros(3, 1)
    wd = sympy.zeros(3, 1)
    vd = sympy.Matrix([0, 0, gravity]) if gravity is not None else sympy.zeros(3, 1)
    T0 = sympy.eye(4)
    for i, T in enumerate(T_parent):
        R = T[:3, :3].T
        r = T[:3, 3]
        w_new = R * w
        v_new = R * (v + skew(w) * r)
        wd_new = R * wd
        vd_new = R * (vd + skew(wd) * r + skew(w) * skew(w) * r)
        if i < len(joints):
            revolute, axis = joints[i]
            k = sympy.Matrix(axis)
            if revolute:
                wd_new = wd_new + skew(R * w) * (qd[i] * k) + qdd[i] * k
                w_new = w_new + qd[i] * k
            else:
                v_new = v_new + qd[i] * k
                vd_new = vd_new + 2 * skew(w_new) * (qd[i] * k) + qdd[i] * k
        w, v, wd, vd = w_new, v_new, wd_new, vd_new
        T0 = T0 * T
    R0 = T0[:3, :3]
    out = list(T0[:3, 3]) + list(R0) + list(R0 * v) + list(R0 * w) + list(R0 * vd) + list(R0 * wd)
    return out


def build(model):
    """Derive with SymPy from a kinerr model's location matrices; returns
    (outputs, sympy args) with the args in kinerr's Evaluator order."""
    T_parent = [sympy.Matrix(T.tolist()).applyfunc(to_sympy) for T in model.T_parent]
    joints = [(j.type.value == "revolute", [to_sympy(c) for c in j.axis]) for j in model.robot.joints]
    s = model.symbols
    qd = [sympy.Symbol(str(x)) for x in s.qd]
    qdd = [sympy.Symbol(str(x)) for x in s.qdd]
    g = sympy.Symbol("g") if model.gravity else None
    return derive(T_parent, joints, qd, qdd, g)


def compile_outputs(outputs, args):
    """``sympy.cse`` then ``sympy.lambdify`` on NumPy: the naive evaluator."""
    replacements, reduced = sympy.cse(outputs)
    function = sympy.lambdify(args, outputs, "numpy", cse=True)
    return function, replacements, reduced
