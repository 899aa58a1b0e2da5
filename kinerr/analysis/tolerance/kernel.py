"""The Monte Carlo kernel: the exact model and the six ``|delta|`` of a sample in one compiled pass."""

from __future__ import annotations

import math

import numpy as np
import symengine as se

from kinerr.numeric import Evaluator, Inputs, compiled


def norms_kernel_outputs(n_outputs: int = 24) -> tuple[list, list]:
    """The nominal outputs as symbols (kernel arguments, internal units) and
    the six ``|delta|`` of :data:`DELTA_QUANTITIES` in interface units, as
    expressions in them and the kernel's real outputs
    (:func:`kinerr.numeric.compiled.real_output`): what the Monte Carlo kernel
    computes for each sample, as :func:`kinerr.numeric.deltas` and ``norms``
    do with NumPy. The orientation is the angle of ``R_nominal R_real^T``."""
    nominal = [se.Symbol(f"kinerr_nominal{j}") for j in range(n_outputs)]
    real = [compiled.real_output(j) for j in range(n_outputs)]
    degrees = se.RealDouble(180.0 / math.pi)
    half = se.RealDouble(0.5)

    def norm(first: int, factor=None):
        value = se.sqrt(sum((nominal[first + i] - real[first + i]) ** 2 for i in range(3)))
        return value if factor is None else factor * value

    N, R = nominal[3:12], real[3:12]

    def a(i, k):  # (R_nominal R_real^T)_ik
        return N[3 * i] * R[3 * k] + N[3 * i + 1] * R[3 * k + 1] + N[3 * i + 2] * R[3 * k + 2]

    s = [half * (a(2, 1) - a(1, 2)), half * (a(0, 2) - a(2, 0)), half * (a(1, 0) - a(0, 1))]
    trace = a(0, 0) + a(1, 1) + a(2, 2)
    angle = degrees * se.atan2(se.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2), half * (trace - 1))
    return nominal, [norm(0), angle, norm(12), norm(15, degrees), norm(18), norm(21, degrees)]


class MonteCarloKernel:
    """The model and the six ``|delta|`` of one sample in one compiled pass
    (:mod:`kinerr.numeric.compiled`): arguments those of the
    :class:`~kinerr.numeric.Evaluator` (interface units, converted in the
    kernel; each error entering as ``u A + B`` of its raw random number ``u``,
    :func:`kinerr.analysis.tolerance.sampling.draw_raw`) followed by the nominal outputs (internal units, one
    value for every row) and the ``A``, ``B`` of every error; output columns
    the 24 real outputs (not kept) and the six norms."""

    def __init__(self, evaluator: Evaluator):
        self.evaluator = evaluator
        nominal, norm_outputs = norms_kernel_outputs(evaluator.n_outputs)
        m = len(evaluator.errors)
        coefficients = [se.Symbol(f"kinerr_sample_{kind}{j}") for kind in "AB" for j in range(m)]
        args = evaluator.args + nominal + coefficients
        scales = np.concatenate(
            [*evaluator.block_scales, [1.0] * int(evaluator.model.gravity), np.ones(len(nominal) + 2 * m)]
        )
        first = len(evaluator.args) + len(nominal)
        start = evaluator.error_columns.start
        affine = {start + j: (first + j, first + m + j) for j in range(m)}
        #: compiled (or found in the disk cache) on first need
        self.lazy = compiled.LazyKernel(
            args, evaluator.model.flat_outputs(), scales=scales, extra=norm_outputs, affine=affine
        )

    @property
    def kernel(self):
        """The compiled kernel if it was found or compiled, else None."""
        return self.lazy._kernel

    def norms(
        self, inputs: Inputs, nominal_row: np.ndarray, raw: list, coefficients: tuple, out: list, size: int
    ) -> None:
        """The six ``|delta|`` of ``size`` samples into the arrays ``out``
        (one per quantity of :data:`DELTA_QUANTITIES`), one thread; ``raw``
        and ``coefficients`` from :func:`kinerr.analysis.tolerance.sampling.draw_raw` and :func:`raw_to_sample`."""
        columns = [*inputs.q, *inputs.qd, *inputs.qdd, *raw, *(v for _, v in inputs.parameters)]
        if self.evaluator.model.gravity:
            columns.append(inputs.g)
        columns += [*nominal_row, *coefficients[0], *coefficients[1]]
        outputs = [None] * self.evaluator.n_outputs + list(out)
        self.kernel.columns(size, columns, outputs, threads=1)
