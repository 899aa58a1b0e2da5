"""The column kernel's C source: its template is a file of the package, read
with importlib.resources, and every placeholder of it is filled."""

import re
import shutil
import subprocess
from importlib import resources

import pytest
import symengine as se

from kinerr.numeric import BatchEvaluator, Evaluator, cprint, kernel_source, numpy_route
from kinerr.numeric.ccache import FLAGS
from kinerr.numeric.kernel_source import TEMPLATE, c_source, nominal_output, real_output
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model


def test_the_template_is_a_file_of_the_package():
    template = resources.files("kinerr.numeric").joinpath(TEMPLATE)
    assert template.is_file()
    text = template.read_text(encoding="utf-8")
    assert text == kernel_source.template_text()
    assert "int ${name}(long start, long stop" in text
    assert "${body}" in text


def test_the_generated_source_has_no_template_placeholder_left():
    x, y, a, b = se.symbols("x y a b")
    sources = [
        c_source([x, y], [se.sin(x) * y], vector_math=False),
        c_source(
            [x, y, a, b],
            [se.sin(x) * y, x**2 + se.cos(y)],
            vector_math=True,
            scales=[0.5, 1.0, 1.0, 1.0],
            zero=[1],
            extra=[nominal_output(0) - real_output(0), se.atan2(real_output(1), x)],
            affine={0: (2, 3)},
        ),
    ]
    for source in sources:
        assert "$" not in source
        assert "int kinerr_columns(long start, long stop" in source
        assert source.endswith("}\n")
    # the column access is written where it is generated (argument k at x[k * xc + i])
    assert "const double kinerr_a0 = (x[0 * xc + i] * x[2 * xc + i] + x[3 * xc + i]) * 0.5;" in sources[1]
    assert "x0[i]" not in sources[1]


def test_one_reading_of_numbers_for_the_c_and_the_numpy_routes():
    third = se.Rational(1, 3)
    assert cprint.real_number(third) == 1 / 3
    x = se.Symbol("x")
    assert numpy_route.numpy_function([x], [x + third])([0.0])[0] == 1 / 3
    assert cprint.c_number(third) == repr(1 / 3)
    assert cprint.c_number(-se.pi) == f"({-3.141592653589793!r})"


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_every_loop_of_the_batch_kernel_is_vectorized(tmp_path):
    """GCC says which loops it vectorized (-fopt-info-vec-optimized): every
    omp simd loop of the PUMA's batch kernel (real, nominal, select, extras)
    must be; a select written as ?: was not (the compiler moved the real
    program into a branch), and the kernel ran scalar."""
    version = subprocess.run(["cc", "--version"], capture_output=True, text=True).stdout
    if "gcc" not in version.lower() and "free software foundation" not in version.lower():
        pytest.skip("not GCC: no -fopt-info")
    model = derive_model(load_robot("puma-560"))
    batch = BatchEvaluator(Evaluator(model, backend="numpy"))
    source = c_source(batch.args, batch.lazy.outputs, **batch.lazy.options)
    path = tmp_path / "kernel.c"
    path.write_text(source)
    flags = [f for f in FLAGS if f not in ("-shared", "-fPIC")]
    proc = subprocess.run(
        ["cc", *flags, "-c", "-o", str(tmp_path / "kernel.o"), str(path), "-fopt-info-vec-optimized"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[:2000]
    lines = source.splitlines()
    loops = [k + 2 for k, line in enumerate(lines) if line == "#pragma omp simd"]  # the for line, 1-based
    assert len(loops) == 4
    vectorized = {int(m) for m in re.findall(r"kernel\.c:(\d+):\d+: optimized: loop vectorized", proc.stderr)}
    # GCC names the loop's line or the first of its body
    missed = [line for line in loops if not {line, line + 1} & vectorized]
    assert not missed, (loops, sorted(vectorized))
