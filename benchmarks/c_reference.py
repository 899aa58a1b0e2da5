"""The practical limit of this machine: the model's expressions, with their
common subexpressions eliminated (SymEngine ``cse``, as kinerr's evaluator
does), written out as C by ``kinerr codegen``, compiled with ``-O3
-march=native`` and looped over the batch in C.

One call evaluates every row of an argument matrix (rows in kinerr's
``Evaluator`` order, internal units) into 24 outputs per row.
"""

from __future__ import annotations

import ctypes
import subprocess
import tempfile
from pathlib import Path

import numpy as np


def c_source(model) -> str:
    """kinerr's generated C for the model (``kinerr codegen --lang c``) and a
    loop over argument rows laid out as kinerr's Evaluator lays them out:
    q, qd, qdd, errors, params (, g); 24 outputs a row."""
    from kinerr.output import codegen

    prog = codegen.program(model)
    n, m, p = model.robot.n, len(prog.inputs["errors"]), len(prog.inputs["params"])
    offsets = {"q": 0, "qd": n, "qdd": 2 * n, "errors": 3 * n, "params": 3 * n + m, "g": 3 * n + m + p}
    width = 3 * n + m + p + (1 if "g" in prog.inputs else 0)
    arguments = ", ".join(f"row + {offsets[group]}" for group in prog.inputs)
    outputs = ", ".join(f"o + {k}" for k in (0, 3, 12, 15, 18, 21))
    loop = [
        "void batch(long n, const double *restrict x, double *restrict out) {",
        "    for (long i = 0; i < n; ++i) {",
        f"        const double *row = x + i * {width};",
        "        double *o = out + i * 24;",
        f"        {prog.name}({arguments}, {outputs});",
        "    }",
        "}",
        "",
    ]
    source = codegen.generate(model, "c", header_name="model.h", angles="rad")  # the kernel's internal units
    return source + "\n" + "\n".join(loop), codegen.generate_c_header(prog)


class CReference:
    """Compiled C for one model; ``__call__(args, out)`` evaluates all rows."""

    def __init__(self, model, args, compiler: str = "cc"):
        outputs = model.flat_outputs()
        self.n_args, self.n_outputs = len(args), len(outputs)
        self.folder = tempfile.TemporaryDirectory(prefix="kinerr-cref-")
        source = Path(self.folder.name) / "model.c"
        library = Path(self.folder.name) / "model.so"
        text, header = c_source(model)
        (Path(self.folder.name) / "model.h").write_text(header)
        source.write_text(text)
        subprocess.run(
            [compiler, "-O3", "-march=native", "-shared", "-fPIC", "-o", str(library), str(source), "-lm"],
            check=True,
            capture_output=True,
        )
        self.library = ctypes.CDLL(str(library))
        self.library.batch.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
        self.library.batch.restype = None

    def __call__(self, args: np.ndarray, out: np.ndarray) -> None:
        assert args.flags.c_contiguous
        assert out.flags.c_contiguous
        assert args.shape[1] == self.n_args
        assert out.shape == (args.shape[0], self.n_outputs)
        self.library.batch(args.shape[0], args.ctypes.data, out.ctypes.data)


# ---------------------------------------------------------------- dynamics


def dynamics_c_source(prog) -> tuple[str, str]:
    """kinerr's generated C for the joint torques (``kinerr codegen --dynamics
    --lang c``) of a :class:`kinerr.output.codegen.DynamicsProgram`, and a loop
    over rows laid out as the generated function's arguments: q, qd, qdd,
    params, errors, g (interface units: deg, deg/s, deg/s^2, mm, m/s^2); 3n
    outputs a row (tau_nominal, tau_real, tau_delta). Returns (source, header)."""
    from kinerr.output import codegen

    n, p, m = len(prog.inputs["q"]), len(prog.inputs["params"]), len(prog.inputs["errors"])
    width = 3 * n + p + m + 1
    offsets = {"q": 0, "qd": n, "qdd": 2 * n, "params": 3 * n, "errors": 3 * n + p}
    arguments = ", ".join(f"row + {offsets[group]}" for group in ("q", "qd", "qdd", "params", "errors"))
    loop = [
        "void batch(long n, const double *restrict x, double *restrict out) {",
        "    for (long i = 0; i < n; ++i) {",
        f"        const double *row = x + i * {width};",
        f"        double *o = out + i * {3 * n};",
        f"        {prog.name}({arguments}, row[{width - 1}], o, o + {n}, o + {2 * n});",
        "    }",
        "}",
        "",
    ]
    source = codegen.render_dynamics(prog, "c", header_name="model.h")
    return source + "\n" + "\n".join(loop), codegen.generate_dynamics_c_header(prog)


class DynamicsCReference:
    """The generated torques compiled (``cc -O2`` by default); ``__call__(rows, out)``
    evaluates every row of :func:`dynamics_c_source`'s layout into ``out`` (N, 3n)."""

    def __init__(self, prog, compiler: str = "cc", flags: tuple = ("-O2",)):
        n, p, m = len(prog.inputs["q"]), len(prog.inputs["params"]), len(prog.inputs["errors"])
        self.n_args, self.n_outputs = 3 * n + p + m + 1, 3 * n
        self.folder = tempfile.TemporaryDirectory(prefix="kinerr-cref-dyn-")
        folder = Path(self.folder.name)
        text, header = dynamics_c_source(prog)
        (folder / "model.h").write_text(header)
        (folder / "model.c").write_text(text)
        library = folder / "model.so"
        subprocess.run(
            [compiler, "-std=c99", *flags, "-shared", "-fPIC", "-o", str(library), str(folder / "model.c"), "-lm"],
            check=True,
            capture_output=True,
        )
        self.library = ctypes.CDLL(str(library))
        self.library.batch.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
        self.library.batch.restype = None

    def __call__(self, rows: np.ndarray, out: np.ndarray) -> None:
        assert rows.flags.c_contiguous
        assert out.flags.c_contiguous
        assert rows.shape[1] == self.n_args
        assert out.shape == (rows.shape[0], self.n_outputs)
        self.library.batch(rows.shape[0], rows.ctypes.data, out.ctypes.data)


# ---------------------------------------------------------------- SIMD, hand-written


def simd_source(args, outputs, zero=()) -> str:
    """A hand-written SIMD build of ``outputs`` (the batch's 24 expressions, in
    internal units in, interface units out) over columns: ``real(n, x, xs, o,
    os)`` and, where ``zero`` (indices of ``args``, the errors) is given,
    ``nominal(n, x, xs, o, os)``: the same outputs with those arguments
    substituted by 0 before the common subexpressions (the specialised nominal
    program). One ``#pragma omp simd`` loop over all ``n`` rows, each
    temporary a local double, argument ``k`` of row ``i`` at ``x[k * xs + i]``,
    output ``j`` at ``o[j * os + i]``: no blocks, no strides, no unit
    conversion, no select; the expressions printed by kinerr's own printer
    (kinerr.numeric.cprint), so that the two builds run the same operations."""
    import symengine as se

    from kinerr.numeric.cprint import c_expression
    from kinerr.symbolic.cse import common_subexpressions, substitute_together

    index = {a: k for k, a in enumerate(args)}

    def leaf(x):
        return se.Symbol(f"a{index[x]}") if isinstance(x, se.Symbol) else x

    def function(name: str, expressions) -> list[str]:
        replacements, reduced = common_subexpressions(expressions, prefix="t", leaf=leaf)
        used = sorted(
            {int(str(s)[1:]) for _, e in replacements for s in e.free_symbols if str(s).startswith("a")}
            | {int(str(s)[1:]) for e in reduced for s in e.free_symbols if str(s).startswith("a")}
        )
        lines = [
            f"void {name}(long n, const double *restrict x, long xs, double *restrict o, long os) {{",
            "#pragma omp simd",
            "    for (long i = 0; i < n; ++i) {",
        ]
        lines += [f"        const double a{k} = x[{k} * xs + i];" for k in used]
        lines += [f"        const double {s} = {c_expression(e)};" for s, e in replacements]
        lines += [f"        o[{j} * os + i] = {c_expression(e)};" for j, e in enumerate(reduced)]
        return [*lines, "    }", "}", ""], len(replacements)

    head = [
        "#include <math.h>",
        "#pragma omp declare simd notinbranch",
        "extern double sin(double);",
        "#pragma omp declare simd notinbranch",
        "extern double cos(double);",
        "static inline double kinerr_sq(double v) { return v * v; }",
        "static inline double kinerr_cube(double v) { return v * v * v; }",
        "",
    ]
    real, n_real = function("real", outputs)
    text = head + real
    counts = {"real": n_real}
    if zero:
        specialised = substitute_together(outputs, {args[k]: se.Integer(0) for k in zero})
        nominal, counts["nominal"] = function("nominal", specialised)
        text += nominal
    return "\n".join(text), counts


#: The hand-written build's flags: those of kinerr's kernel at -O3
#: (no -ffp-contract=off: the compiler may fuse multiply-adds).
SIMD_FLAGS = ("-O3", "-march=native", "-fopenmp-simd", "-fno-builtin-sin", "-fno-builtin-cos", "-fno-math-errno")


class SimdReference:
    """:func:`simd_source` compiled (``SIMD_FLAGS``, libmvec); ``real(columns,
    out)`` and ``nominal(columns, out)`` evaluate every row of a column-major
    ``(N, n_args)`` argument array (internal units) into a column-major
    ``(N, n_outputs)`` array, one thread. ``counts``: the temporaries of each program."""

    def __init__(self, args, outputs, zero=(), compiler: str = "cc", flags: tuple = SIMD_FLAGS):
        self.n_args, self.n_outputs = len(args), len(outputs)
        self.folder = tempfile.TemporaryDirectory(prefix="kinerr-simd-ref-")
        folder = Path(self.folder.name)
        text, self.counts = simd_source(args, outputs, zero)
        (folder / "simd.c").write_text(text)
        library = folder / "simd.so"
        subprocess.run(
            [compiler, *flags, "-shared", "-fPIC", "-o", str(library), str(folder / "simd.c"), "-lmvec", "-lm"],
            check=True,
            capture_output=True,
        )
        self.library = ctypes.CDLL(str(library))
        for name in ("real", "nominal") if zero else ("real",):
            function = getattr(self.library, name)
            function.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p, ctypes.c_long]
            function.restype = None

    def _call(self, name: str, columns: np.ndarray, out: np.ndarray) -> None:
        assert columns.flags.f_contiguous
        assert out.flags.f_contiguous
        assert columns.shape[1] == self.n_args
        assert out.shape == (columns.shape[0], self.n_outputs)
        n = columns.shape[0]
        getattr(self.library, name)(n, columns.ctypes.data, n, out.ctypes.data, n)

    def real(self, columns: np.ndarray, out: np.ndarray) -> None:
        self._call("real", columns, out)

    def nominal(self, columns: np.ndarray, out: np.ndarray) -> None:
        self._call("nominal", columns, out)
