"""Fixtures shared by the whole suite.

The models are derived once per test session (once per worker under
``pytest -n``): a derived model (:func:`kinerr.derive_model`,
:func:`kinerr.derive_dynamics`) is a frozen dataclass, so no test can change
it. Each calibration measurement model (:class:`MeasurementModel`, its tool
pose and error Jacobian compiled once) is shared too; it holds no input of a
test, only its compiled functions.

The oracles and other helpers are in the package ``tests/helpers``
(``from helpers.oracles import ...``). The slowest tests (about 5 s or more
each in a run of ``pytest -n auto --durations=30``) carry ``@pytest.mark.slow``:
``pytest -n auto -m "not slow"`` leaves them out while developing.
"""

import os
import tempfile
from pathlib import Path

import pytest

from kinerr.analysis.calibration import MeasurementModel
from kinerr.robot import load_robot
from kinerr.symbolic import derive_dynamics, derive_model

FANUC = "fanuc-lr-mate-100ib"


@pytest.fixture(scope="session")
def fanuc():
    """The kinematic model of the FANUC LR Mate 100iB in its file's error model."""
    return derive_model(load_robot(FANUC))


@pytest.fixture(scope="session")
def fanuc_full():
    """The FANUC LR Mate 100iB in the ``full`` error model (six errors per link frame)."""
    return derive_model(load_robot(FANUC, error_model="full"))


@pytest.fixture(scope="session")
def puma():
    """The kinematic model of the PUMA 560 in its file's error model (``dh``)."""
    return derive_model(load_robot("puma-560"))


@pytest.fixture(scope="session")
def puma_dynamics():
    """The dynamic model (joint torques) of the PUMA 560, the robot with published mass properties."""
    return derive_dynamics(load_robot("puma-560"))


@pytest.fixture(scope="session")
def fanuc_measurement(fanuc):
    """The calibration measurement model of :func:`fanuc`."""
    return MeasurementModel(fanuc)


@pytest.fixture(scope="session")
def puma_measurement(puma):
    """The calibration measurement model of :func:`puma` (``dh`` errors)."""
    return MeasurementModel(puma)


@pytest.fixture(scope="session", autouse=True)
def session_cache():
    """The compiled kernels and cached functions of the whole session (of each
    worker under ``pytest -n``) in one private temporary folder, never in the
    user's cache: every test and every CLI it runs sees ``KINERR_CACHE_DIR``."""
    with tempfile.TemporaryDirectory(prefix="kinerr-test-cache-") as folder, pytest.MonkeyPatch.context() as patch:
        os.chmod(folder, 0o700)
        patch.setenv("KINERR_CACHE_DIR", folder)
        yield Path(folder)


@pytest.fixture
def kernel_cache(session_cache, monkeypatch):
    """The session's private folder of compiled kernels (so each model
    compiles once), and no thread count from the environment."""
    folder = session_cache
    monkeypatch.setenv("KINERR_CACHE_DIR", str(folder))
    monkeypatch.delenv("KINERR_THREADS", raising=False)
    return folder
