"""The column kernel's C source: its template is a file of the package, read
with importlib.resources, and every placeholder of it is filled."""

from importlib import resources

import symengine as se

from kinerr.numeric import cprint, kernel_source, numpy_route
from kinerr.numeric.kernel_source import TEMPLATE, c_source, nominal_output, real_output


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
    assert numpy_route._constant(third) == 1 / 3
    assert cprint.c_number(third) == repr(1 / 3)
    assert cprint.c_number(-se.pi) == f"({-3.141592653589793!r})"
