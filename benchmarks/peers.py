"""Compiled peers for the speed benchmark: SymForce's generated C++ and
CasADi's generated C for the same outputs as kinerr's evaluator.

    python benchmarks/peers.py [--robots NAME,...] [--n N] [--repeats R] [--check]

For a derived model and its :class:`kinerr.numeric.Evaluator`, each peer
computes the evaluator's 24 outputs (``model.flat_outputs()``: position (mm),
rotation (row by row), v (mm/s), omega (rad/s), v_dot (mm/s^2), omega_dot
(rad/s^2), all in {0}) from the evaluator's argument rows (``evaluator.args``:
q, qd, qdd, errors, parameters (, g), internal units rad and mm), one row
after the other in a compiled loop, on one core, with no Python per row:

* the model's expression graph is exported once, one entry per distinct
  subexpression (:func:`expression_graph`: a small operator language of
  ``add``, ``mul``, ``pow``, ``sin``, ``cos``, ... over earlier entries, numbers
  as exact strings), so that the shared subexpressions of the outputs stay
  shared (a model written out as trees grows exponentially with its joints);
* **SymForce**: the graph rebuilt with ``symforce.symbolic`` and passed to
  ``symforce.codegen.Codegen`` with ``CppConfig`` (scalar inputs, the 24
  outputs as one ``Eigen::Map``), then compiled with ``c++ -O3 -march=native``
  beside an ``extern "C"`` loop over the rows;
* **CasADi**: the graph rebuilt as ``casadi.SX``, ``casadi.Function("f", [x],
  [y])`` written out by ``casadi.CodeGenerator`` as C, compiled with ``cc -O3
  -march=native`` beside a loop calling ``f(arg, res, iw, w, 0)`` with its work
  arrays (CasADi's calling convention); no ``map``, no OpenMP.

Why SymForce runs in another interpreter: the SymForce wheel ships a
top-level ``symengine`` package of its own (a fork, 0.11, built without LLVM),
and installing it replaced the real SymEngine in kinerr's environment, so that
kinerr's evaluator quietly fell back to NumPy. SymForce is therefore never
imported beside kinerr: its code generation runs in a subprocess of the
interpreter named by the environment variable ``KINERR_SYMFORCE_PYTHON`` (a
virtual environment with symforce and numpy, without kinerr), which runs this
file with ``--symforce-codegen GRAPH OUTDIR``; that mode imports nothing of
kinerr (this module imports only the standard library and NumPy at its top).
Without the variable, the SymForce peer is reported unavailable with the
reason. The generated header needs Eigen's headers only (no ``sym`` runtime
headers for scalar and matrix arguments): taken from ``KINERR_EIGEN_INCLUDE``,
the copy CasADi's wheel ships, or ``/usr/include/eigen3``. CasADi's wheel
holds only the ``casadi`` package and can live in kinerr's environment.

For benchmarks/run.py: :func:`build_peers` (model, evaluator) gives the
SymForce and CasADi :class:`Peer` objects (``name``, ``build_s``,
``call(rows, out)``, or ``call=None`` and a ``reason``; it never raises),
:func:`kinerr_contenders` kinerr's scalar C and evaluator as peers alike,
:func:`random_rows` the argument rows (real, then nominal), :func:`check` the
agreement and :func:`time_peers` the figures of all of them taking turns.

Every peer is checked against the evaluator before it is timed
(:func:`check`: largest error of each output vector relative to its largest
component, at most 1e-12, over a few hundred random rows, real and nominal).
``--check`` does only that, on the FANUC, and fails (exit 1) when a peer
disagrees or cannot be built: the check for CI, which does not install the
``bench`` extra by its test command.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_ROBOTS = ("fanuc-lr-mate-100ib", "puma-560", "franka-panda")
#: The output vectors of ``model.flat_outputs()`` and their sizes, in order.
VECTORS = (("position", 3), ("rotation", 9), ("v", 3), ("omega", 3), ("v_dot", 3), ("omega_dot", 3))
TOLERANCE = 1e-12
#: Build details printed under the table.
DETAILS = (
    "codegen_s_with_interpreter_start",
    "codegen_s",
    "compile_s",
    "symforce",
    "casadi",
    "symforce_total_ops",
    "work_w",
)
FLAGS = ("-O3", "-march=native")
FUNCTION = "kinerr_peer"
#: SymEngine functions of one or two arguments the graph may hold, by class name.
FUNCTIONS = {
    "sin": "sin",
    "cos": "cos",
    "tan": "tan",
    "exp": "exp",
    "log": "log",
    "asin": "asin",
    "acos": "acos",
    "atan": "atan",
    "ATan2": "atan2",
    "Abs": "abs",
}


# ---------------------------------------------------------------- the graph


def expression_graph(args, outputs) -> dict:
    """The outputs as a straight-line list of operations, one per distinct
    subexpression, each referring to earlier entries by index:

    ``["arg", k]`` (the k-th argument), ``["int", "-3"]``, ``["rational", "1",
    "3"]``, ``["real", "0.1"]`` (Python's shortest round-trip repr), ``["pi"]``,
    ``["e"]``, ``["add", [i, j, ...]]``, ``["mul", [i, j, ...]]``, ``["pow", i,
    j]``, ``[name, i]`` or ``["atan2", i, j]`` for a function of
    :data:`FUNCTIONS`. Returns ``{"n_args", "nodes", "outputs"}``.

    The walk is iterative and visits each distinct node once (a dictionary
    keyed by the SymEngine expression), so its cost is linear in the size of
    the graph, not of the trees.
    """
    import symengine as se

    index = {a: k for k, a in enumerate(args)}
    ids: dict = {}
    nodes: list = []
    for root in outputs:
        stack = [(root, False)]
        while stack:
            e, ready = stack.pop()
            if e in ids:
                continue
            if e in index:
                ids[e] = len(nodes)
                nodes.append(["arg", index[e]])
                continue
            if not ready and e.args:
                stack.append((e, True))
                stack.extend((a, False) for a in e.args if a not in ids)
                continue
            ids[e] = len(nodes)
            nodes.append(_node(e, [ids[a] for a in e.args], se))
    return {"n_args": len(args), "nodes": nodes, "outputs": [ids[e] for e in outputs]}


def _node(e, children: list, se) -> list:
    kind = type(e).__name__
    if isinstance(e, se.Symbol):
        raise ValueError(f"symbol {e} is not an argument of the evaluator")
    if isinstance(e, se.Integer):
        return ["int", str(int(e))]
    if isinstance(e, se.Rational):
        p, q = e.get_num_den()
        return ["rational", str(int(p)), str(int(q))]
    if isinstance(e, se.RealDouble):
        return ["real", repr(float(e))]
    if e == se.pi:
        return ["pi"]
    if e == se.E:
        return ["e"]
    if isinstance(e, se.Add):
        return ["add", children]
    if isinstance(e, se.Mul):
        return ["mul", children]
    if isinstance(e, se.Pow):
        return ["pow", *children]
    if kind in FUNCTIONS:
        return [FUNCTIONS[kind], *children]
    raise ValueError(f"no peer translation for {kind} ({e})")


def rebuild(graph: dict, x: list, api) -> list:
    """The graph's outputs rebuilt from the argument expressions ``x`` with the
    operations of ``api``: ``number(kind, *text)``, ``add(terms)``,
    ``mul(factors)``, ``pow(base, exponent, exponent_node)`` and one function
    per name of :data:`FUNCTIONS` (attributes of ``api``). Each entry is
    built once, so shared subexpressions stay shared."""
    values = []
    for node in graph["nodes"]:
        op = node[0]
        if op == "arg":
            values.append(x[node[1]])
        elif op in ("int", "rational", "real", "pi", "e"):
            values.append(api.number(op, *node[1:]))
        elif op == "add":
            values.append(api.add([values[i] for i in node[1]]))
        elif op == "mul":
            values.append(api.mul([values[i] for i in node[1]]))
        elif op == "pow":
            values.append(api.pow(values[node[1]], values[node[2]], graph["nodes"][node[2]]))
        else:
            values.append(getattr(api, op)(*(values[i] for i in node[1:])))
    return [values[i] for i in graph["outputs"]]


def _sum(terms):
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


def _product(factors):
    total = factors[0]
    for f in factors[1:]:
        total = total * f
    return total


# ---------------------------------------------------------------- peers


@dataclass
class Peer:
    """One contender: ``call(rows, out)`` evaluates every row of a C-contiguous
    argument matrix (N, n_args), internal units, into ``out`` (N, 24).
    ``call`` is None when the peer could not be built; ``reason`` says why."""

    name: str
    build_s: float = float("nan")
    call: Callable[[np.ndarray, np.ndarray], None] | None = None
    reason: str = ""
    detail: dict = field(default_factory=dict)
    keep: object = None  # what must outlive the call (temporary folder, library)

    @property
    def available(self) -> bool:
        return self.call is not None


def _compile(compiler: str, source: Path, library: Path, extra: tuple = ()) -> float:
    if shutil.which(compiler) is None:
        raise RuntimeError(f"no {compiler} on PATH")
    start = time.perf_counter()
    proc = subprocess.run(
        [compiler, *FLAGS, "-shared", "-fPIC", *extra, "-o", str(library), str(source), "-lm"],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{compiler} failed: {proc.stderr.strip().splitlines()[-1:]}")
    return time.perf_counter() - start


def _batch_function(library: Path, n_args: int, n_outputs: int):
    lib = ctypes.CDLL(str(library))
    lib.batch.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
    lib.batch.restype = None

    def call(rows: np.ndarray, out: np.ndarray) -> None:
        assert rows.flags.c_contiguous, "argument rows must be C-contiguous"
        assert out.flags.c_contiguous, "outputs must be C-contiguous"
        assert rows.dtype == out.dtype == np.float64, "float64 only"
        assert rows.shape[1] == n_args, f"{n_args} arguments a row"
        assert out.shape == (rows.shape[0], n_outputs), f"outputs of shape (N, {n_outputs})"
        lib.batch(rows.shape[0], rows.ctypes.data, out.ctypes.data)

    return lib, call


class _CasadiApi:
    def __init__(self, ca):
        self.ca = ca
        for name in FUNCTIONS.values():
            setattr(self, name, getattr(ca, "fabs" if name == "abs" else name))

    def number(self, kind, *text):
        import math

        if kind == "rational":
            return self.ca.SX(float(Fraction(int(text[0]), int(text[1]))))
        if kind == "pi":
            return self.ca.SX(math.pi)
        if kind == "e":
            return self.ca.SX(math.e)
        return self.ca.SX(float(text[0]))

    add, mul = staticmethod(_sum), staticmethod(_product)

    def pow(self, base, exponent, node):
        if node[0] == "int":
            k = int(node[1])
            return self.ca.constpow(base, k) if k not in (2, -1) else (base * base if k == 2 else 1 / base)
        if node[0] == "rational" and node[1:] == ["1", "2"]:
            return self.ca.sqrt(base)
        return self.ca.power(base, exponent)


CASADI_DRIVER = """
#include "{name}.c"

void batch(long n, const double *x, double *out) {{
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    {name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    const casadi_real *arg[sz_arg > 0 ? sz_arg : 1];
    casadi_real *res[sz_res > 0 ? sz_res : 1];
    casadi_int iw[sz_iw > 0 ? sz_iw : 1];
    casadi_real w[sz_w > 0 ? sz_w : 1];
    for (long i = 0; i < n; ++i) {{
        arg[0] = x + i * {n_args};
        res[0] = out + i * {n_outputs};
        {name}(arg, res, iw, w, 0);
    }}
}}
"""


def casadi_peer(graph: dict, compiler: str = "cc") -> Peer:
    """CasADi's generated C for the graph, compiled and looped in C."""
    peer = Peer("CasADi C")
    try:
        import casadi as ca
    except ImportError as exc:
        peer.reason = f"casadi not installed ({exc}); pip install -e '.[bench]'"
        return peer
    start = time.perf_counter()
    x = ca.SX.sym("x", graph["n_args"])
    outputs = rebuild(graph, [x[k] for k in range(graph["n_args"])], _CasadiApi(ca))
    function = ca.Function(FUNCTION, [x], [ca.vertcat(*outputs)])
    folder = tempfile.TemporaryDirectory(prefix="kinerr-casadi-")
    path = Path(folder.name)
    generator = ca.CodeGenerator(f"{FUNCTION}.c", {"with_header": False})
    generator.add(function)
    generator.generate(str(path) + os.sep)
    codegen_s = time.perf_counter() - start
    driver = path / "driver.c"
    driver.write_text(CASADI_DRIVER.format(name=FUNCTION, n_args=graph["n_args"], n_outputs=len(outputs)))
    compile_s = _compile(compiler, driver, path / "peer.so")
    lib, peer.call = _batch_function(path / "peer.so", graph["n_args"], len(outputs))
    peer.build_s = codegen_s + compile_s
    peer.detail = {"codegen_s": codegen_s, "compile_s": compile_s, "casadi": ca.__version__, "work_w": function.sz_w()}
    peer.keep = (folder, lib)
    return peer


# SymForce, in its own interpreter --------------------------------------


class _SymforceApi:
    def __init__(self, sf):
        self.sf = sf
        for name in FUNCTIONS.values():
            setattr(self, name, getattr(sf, "Abs" if name == "abs" else name))

    def number(self, kind, *text):
        sf = self.sf
        if kind == "int":
            return sf.Integer(int(text[0]))
        if kind == "rational":
            return sf.Rational(int(text[0]), int(text[1]))
        if kind == "pi":
            return sf.pi
        if kind == "e":
            return sf.E
        return sf.Float(float(text[0]))

    add, mul = staticmethod(_sum), staticmethod(_product)

    def pow(self, base, exponent, node):
        return base**exponent


def symforce_codegen(graph_file: Path, out_dir: Path) -> None:
    """Run in the SymForce interpreter: rebuild the graph with
    ``symforce.symbolic``, generate ``{out_dir}/kinerr_peer.h`` (namespace
    ``sym``, function ``KinerrPeer``) and print a JSON line of timings."""
    import logging

    import symforce

    symforce.set_symbolic_api("symengine")
    symforce.set_log_level("error")
    logging.getLogger("symforce").setLevel(logging.ERROR)
    import symforce.symbolic as sf
    from symforce.codegen import Codegen, CppConfig
    from symforce.codegen.codegen_config import RenderTemplateConfig
    from symforce.values import Values

    graph = json.loads(graph_file.read_text())
    start = time.perf_counter()
    x = [sf.Symbol(f"a{k}") for k in range(graph["n_args"])]
    outputs = rebuild(graph, x, _SymforceApi(sf))
    rebuilt_s = time.perf_counter() - start
    config = CppConfig(use_maps_for_outputs=True, render_template_config=RenderTemplateConfig(autoformat=False))
    codegen = Codegen(
        inputs=Values(**{str(s): s for s in x}),
        outputs=Values(out=sf.Matrix(outputs)),
        config=config,
        name=FUNCTION,
        return_key=None,
    )
    codegen.generate_function(output_dir=out_dir, skip_directory_nesting=True)
    timings = {"rebuild_s": rebuilt_s, "codegen_s": time.perf_counter() - start, "symforce": symforce.__version__}
    print(json.dumps(timings))


SYMFORCE_DRIVER = """
#include "{name}.h"

extern "C" void batch(long n, const double *x, double *out) {{
    for (long i = 0; i < n; ++i) {{
        const double *r = x + i * {n_args};
        sym::KinerrPeer<double>({arguments}, Eigen::Map<Eigen::Matrix<double, {n_outputs}, 1>>(out + i * {n_outputs}));
    }}
}}
"""


def eigen_include() -> Path | None:
    """Eigen's headers: ``KINERR_EIGEN_INCLUDE``, CasADi's copy, or the system's."""
    candidates = []
    if os.environ.get("KINERR_EIGEN_INCLUDE"):
        candidates.append(Path(os.environ["KINERR_EIGEN_INCLUDE"]))
    spec = importlib.util.find_spec("casadi")
    if spec is not None and spec.origin:
        candidates.append(Path(spec.origin).parent / "include" / "eigen3")
    candidates.append(Path("/usr/include/eigen3"))
    return next((c for c in candidates if (c / "Eigen" / "Core").is_file()), None)


def symforce_peer(graph: dict, python: str | None = None, compiler: str = "c++") -> Peer:
    """SymForce's generated C++ for the graph (code generated by the
    interpreter ``python``, default ``$KINERR_SYMFORCE_PYTHON``), compiled here."""
    peer = Peer("SymForce C++")
    python = python or os.environ.get("KINERR_SYMFORCE_PYTHON")
    if not python:
        peer.reason = (
            "KINERR_SYMFORCE_PYTHON is not set (a Python with symforce, apart from kinerr's: "
            "symforce's wheel replaces symengine)"
        )
        return peer
    include = eigen_include()
    if include is None:
        peer.reason = "no Eigen headers (set KINERR_EIGEN_INCLUDE or install casadi)"
        return peer
    folder = tempfile.TemporaryDirectory(prefix="kinerr-symforce-")
    path = Path(folder.name)
    (path / "graph.json").write_text(json.dumps(graph))
    start = time.perf_counter()
    proc = subprocess.run(
        [python, "-I", str(Path(__file__).resolve()), "--symforce-codegen", str(path / "graph.json"), str(path)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines() or ["(no output)"]
        peer.reason = f"symforce code generation failed: {lines[-1]}"
        return peer
    codegen_wall_s = time.perf_counter() - start
    timings = json.loads(proc.stdout.strip().splitlines()[-1])
    n_outputs = len(graph["outputs"])
    header = (path / f"{FUNCTION}.h").read_text()
    ops = [line.split(":")[1].strip() for line in header.splitlines() if "Total ops:" in line]
    driver = path / "driver.cc"
    arguments = ", ".join(f"r[{k}]" for k in range(graph["n_args"]))
    driver.write_text(
        SYMFORCE_DRIVER.format(name=FUNCTION, n_args=graph["n_args"], n_outputs=n_outputs, arguments=arguments)
    )
    compile_s = _compile(compiler, driver, path / "peer.so", ("-I", str(path), "-I", str(include)))
    lib, peer.call = _batch_function(path / "peer.so", graph["n_args"], n_outputs)
    peer.build_s = codegen_wall_s + compile_s
    peer.detail = {
        "codegen_s_with_interpreter_start": codegen_wall_s,
        "codegen_s": timings["codegen_s"],
        "compile_s": compile_s,
        "symforce": timings["symforce"],
        "symforce_total_ops": int(ops[0]) if ops else None,
    }
    peer.keep = (folder, lib)
    return peer


def _unavailable(name: str, exc: BaseException) -> Peer:
    text = str(exc).strip().splitlines()
    return Peer(name, reason=f"{type(exc).__name__}: {text[0] if text else ''}")


def build_peers(model, evaluator, names=("symforce", "casadi")) -> dict[str, Peer]:
    """SymForce's and CasADi's compiled code for ``model.flat_outputs()`` with
    the argument order of ``evaluator.args``. A peer that cannot be built is
    returned with ``call=None`` and its reason; this never raises."""
    builders = {"symforce": ("SymForce C++", symforce_peer), "casadi": ("CasADi C", casadi_peer)}
    try:
        graph = expression_graph(evaluator.args, model.flat_outputs())
    except ValueError as exc:  # an operation the peers' translation does not know
        return {name: _unavailable(builders[name][0], exc) for name in names}
    peers = {}
    for name in names:
        label, builder = builders[name]
        try:
            peers[name] = builder(graph)
        except Exception as exc:  # a peer's failure is reported, never fatal
            peers[name] = _unavailable(label, exc)
    return peers


def kinerr_contenders(model, evaluator) -> dict[str, Peer]:
    """kinerr's own rows beside the peers: the scalar C reference
    (benchmarks/c_reference.py) and the evaluator (its compiled function
    called on all rows, one core)."""
    out = {}
    try:
        sys.path.insert(0, str(HERE))
        import c_reference

        start = time.perf_counter()
        cref = c_reference.CReference(model, evaluator.args)
        out["c_reference"] = Peer("kinerr scalar C", time.perf_counter() - start, cref, keep=cref)
    except Exception as exc:
        out["c_reference"] = _unavailable("kinerr scalar C", exc)
    from kinerr.numeric import Evaluator

    start = time.perf_counter()
    fresh = Evaluator(model, backend=evaluator.backend)
    build_s = time.perf_counter() - start
    function = fresh._function  # the compiled function behind Evaluator.raw, called with out=

    def call(rows: np.ndarray, result: np.ndarray) -> None:
        function(rows, out=result)

    # checked like the others: a second compilation of the same model, called with out=, against evaluator.raw
    detail = {"reference_of_the_check": True}
    out["evaluator"] = Peer(f"kinerr Evaluator ({evaluator.backend})", build_s, call, detail=detail, keep=fresh)
    return out


# ---------------------------------------------------------------- check and time


def random_rows(evaluator, n_configs: int, seed: int = 0) -> np.ndarray:
    """Argument rows (2 n_configs, n_args), internal units: n_configs real rows
    (random q in +-120 deg, qd +-200 deg/s, qdd +-500 deg/s^2, errors +-0.2 in
    their unit, a different draw per row, the robot's nominal parameters), then
    the same configurations nominal (errors 0)."""
    rng = np.random.default_rng(seed)
    robot = evaluator.model.robot
    n, m = robot.n, len(evaluator.errors)
    real = evaluator.arguments(
        rng.uniform(-120, 120, (n_configs, n)),
        rng.uniform(-200, 200, (n_configs, n)),
        rng.uniform(-500, 500, (n_configs, n)),
        rng.uniform(-0.2, 0.2, (n_configs, m)),
        [v for _, v in robot.parameters],
    )
    nominal = real.copy()
    nominal[:, evaluator.error_columns] = 0.0
    return np.ascontiguousarray(np.vstack([real, nominal]))


def relative_errors(values: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """For each output vector (position, rotation, v, omega, v_dot, omega_dot):
    the largest ``|value - reference|`` over its components and rows, each row
    divided by the largest ``|component|`` of the reference vector in that row."""
    out, k = {}, 0
    for name, size in VECTORS:
        ref, val = reference[:, k : k + size], values[:, k : k + size]
        scale = np.maximum(np.abs(ref).max(axis=1), np.finfo(float).tiny)
        out[name] = float((np.abs(val - ref).max(axis=1) / scale).max())
        k += size
    return out


def check(peer: Peer, evaluator, rows: np.ndarray, tolerance: float = TOLERANCE) -> float:
    """The peer against ``evaluator.raw`` on ``rows``: the largest relative
    error of :func:`relative_errors`; AssertionError if above ``tolerance``
    (or if any value is not finite)."""
    reference = evaluator.raw(rows)
    out = np.full((rows.shape[0], reference.shape[1]), np.nan)
    peer.call(rows, out)
    assert np.isfinite(out).all(), f"{peer.name}: non-finite outputs"
    errors = relative_errors(out, reference)
    worst = max(errors.values())
    assert worst <= tolerance, f"{peer.name} disagrees with the evaluator: {errors}"
    return worst


def time_peers(peers: dict[str, Peer], rows: np.ndarray, repeats: int) -> dict[str, dict]:
    """Median wall and calling-thread CPU time (``time.thread_time``) of each
    ``peer.call(rows, out)`` over ``repeats`` runs, in ns per configuration
    (two rows: real and nominal). The peers take turns, one run each per
    round after a warm-up round, so that a change in the machine's load falls
    on all of them alike; the 1-minute load average is kept beside."""
    out = np.empty((rows.shape[0], 24))
    samples = {key: ([], []) for key in peers}
    for peer in peers.values():
        peer.call(rows, out)
    load = [os.getloadavg()[0]]
    for _ in range(repeats):
        for key, peer in peers.items():
            w, c = time.perf_counter(), time.thread_time()
            peer.call(rows, out)
            samples[key][1].append(time.thread_time() - c)
            samples[key][0].append(time.perf_counter() - w)
        load.append(os.getloadavg()[0])
    per = 1e9 / (rows.shape[0] / 2)
    return {
        key: {
            "wall_ns": statistics.median(wall) * per,
            "cpu_ns": statistics.median(cpu) * per,
            "wall_min_ns": min(wall) * per,
            "wall_max_ns": max(wall) * per,
            "load_1min": statistics.median(load),
        }
        for key, (wall, cpu) in samples.items()
    }


# ---------------------------------------------------------------- CLI


def bench_robot(name: str, n_configs: int, repeats: int, check_rows: int, timing: bool) -> dict:
    from kinerr.numeric import Evaluator
    from kinerr.robot import load_robot
    from kinerr.symbolic import derive_model

    model = derive_model(load_robot(name))
    evaluator = Evaluator(model)
    contenders = {**kinerr_contenders(model, evaluator), **build_peers(model, evaluator)}
    rows_check = random_rows(evaluator, check_rows, seed=1)
    report = {"robot": name, "joints": model.robot.n, "n_args": len(evaluator.args), "contenders": {}}
    for key, peer in contenders.items():
        entry = {"name": peer.name, "available": peer.available, "reason": peer.reason, "build_s": peer.build_s}
        entry.update(peer.detail)
        if peer.available:
            try:
                entry["check_error"] = check(peer, evaluator, rows_check)
                entry["agrees"] = True
            except AssertionError as exc:
                entry["agrees"], entry["reason"] = False, str(exc)
        report["contenders"][key] = entry
    if timing:
        agreed = {key: peer for key, peer in contenders.items() if report["contenders"][key].get("agrees")}
        for key, figures in time_peers(agreed, random_rows(evaluator, n_configs), repeats).items():
            report["contenders"][key].update(figures)
    return report


def print_report(report: dict, n_configs: int, repeats: int, check_rows: int) -> None:
    timed = f"N = {n_configs:,} configurations (nominal + real: 2 rows each), median of {repeats}, one core"
    print(
        f"\n{report['robot']}: {report['joints']} joints, {report['n_args']} arguments, 24 outputs; "
        f"checked on {2 * check_rows} rows; " + (timed if n_configs else "not timed")
    )
    print(
        f"  {'contender':28s} {'build s':>8s} {'check err':>10s} {'wall ns/cfg':>12s} "
        f"{'cpu ns/cfg':>11s} {'min..max wall':>17s} {'load':>5s}"
    )
    for entry in report["contenders"].values():
        if not entry["available"] or not entry.get("agrees"):
            status = "unavailable" if not entry["available"] else "DISAGREES"
            print(f"  {entry['name']:28s} {status}: {entry['reason']}")
            continue
        error = "reference" if entry.get("reference_of_the_check") else f"{entry['check_error']:.1e}"
        line = f"  {entry['name']:28s} {entry['build_s']:8.3f} {error:>10s}"
        if "wall_ns" in entry:
            line += (
                f" {entry['wall_ns']:12.1f} {entry['cpu_ns']:11.1f}"
                f" {entry['wall_min_ns']:8.1f}..{entry['wall_max_ns']:<8.1f} {entry['load_1min']:5.2f}"
            )
        print(line)
    for entry in report["contenders"].values():
        parts = [f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in entry.items() if k in DETAILS]
        if parts and entry["available"]:
            print(f"    {entry['name']}: " + ", ".join(parts))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--robots", help=f"comma-separated robot names (default: {','.join(DEFAULT_ROBOTS)}; with --check, the first)"
    )
    parser.add_argument("--n", type=int, default=100_000, help="configurations timed (2 rows each)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--check-rows", type=int, default=200, help="configurations of the check (2 rows each)")
    parser.add_argument(
        "--check", action="store_true", help="only check the peers against the evaluator (FANUC unless --robots)"
    )
    parser.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    parser.add_argument("--symforce-codegen", nargs=2, metavar=("GRAPH", "OUTDIR"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.symforce_codegen:
        symforce_codegen(Path(args.symforce_codegen[0]), Path(args.symforce_codegen[1]))
        return 0
    robots = args.robots.split(",") if args.robots else list(DEFAULT_ROBOTS[:1] if args.check else DEFAULT_ROBOTS)
    print(f"load average (1, 5, 15 min) at start: {os.getloadavg()}; cores: {os.cpu_count()}")
    reports = []
    for name in robots:
        report = bench_robot(name, args.n, args.repeats, args.check_rows, timing=not args.check)
        print_report(report, 0 if args.check else args.n, args.repeats, args.check_rows)
        reports.append(report)
    print(f"\nload average at end: {os.getloadavg()}")
    if args.json:
        Path(args.json).write_text(json.dumps(reports, indent=1) + "\n")
    entries = [(r["robot"], e) for r in reports for e in r["contenders"].values()]
    disagreeing = [f"{robot}: {e['name']}" for robot, e in entries if e["available"] and not e["agrees"]]
    missing = [f"{robot}: {e['name']}" for robot, e in entries if not e["available"]]
    if disagreeing:
        print("DISAGREEING: " + "; ".join(disagreeing))
    if missing:
        print("unavailable: " + "; ".join(missing))
    # --check is the CI gate: a peer that cannot be built fails it too, rather than passing unseen
    return 1 if disagreeing or (args.check and missing) else 0


if __name__ == "__main__":
    sys.exit(main())
