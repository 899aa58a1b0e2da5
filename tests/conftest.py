"""Fixtures shared by the whole suite.

The models are derived once per test session (once per worker under
``pytest -n``): a derived model (:func:`kinerr.derive_model`,
:func:`kinerr.derive_dynamics`) is a frozen dataclass, so no test can change
it. Each calibration measurement model (:class:`MeasurementModel`, its tool
pose and error Jacobian compiled once) is shared too; it holds no input of a
test, only its compiled functions.

The oracles and other helpers are in the package ``tests/helpers``
(``from helpers.oracles import ...``). The slowest tests are marked ``slow`` here
(:data:`SLOW`).
"""

import pytest

from kinerr.analysis.calibration import MeasurementModel
from kinerr.robot import load_robot
from kinerr.symbolic import derive_dynamics, derive_model

FANUC = "fanuc-lr-mate-100ib"

#: The slowest tests (about 5 s or more each in a run of ``pytest -n auto --durations=30``),
#: marked ``slow`` here: ``pytest -n auto -m "not slow"`` leaves them out while developing.
#: Node ids without their parameters (every parameter set of a test is marked).
SLOW = frozenset(
    {
        "tests/analysis/test_torque_errors.py::test_cli_gravity_and_payload",
        "tests/cli/test_cli.py::test_derive_json_reads_back_with_sympify",
        "tests/cli/test_cli.py::test_errors_option_replaces_the_error_model",
        "tests/cli/test_cli_contract.py::test_csv_files_keep_the_cli_contract",
        "tests/cli/test_cli_contract.py::test_option_vectors_keep_the_cli_contract",
        "tests/cli/test_cli_contract.py::test_robot_files_keep_the_cli_contract",
        "tests/cli/test_cli_contract.py::test_trajectory_option_vectors_keep_the_cli_contract",
        "tests/cli/test_crash_safety.py::test_a_save_killed_at_random_moments_leaves_the_old_or_the_new_file",
        "tests/output/test_report_calibration.py::test_calibration_section_renders_in_headless_chromium",
        "tests/output/test_report_calibration.py::test_report_json_summary_names_the_calibration",
        "tests/output/test_report_calibration.py::test_report_with_calibration_holds_the_numbers_and_two_more_images",
        "tests/output/test_report_dynamics.py::test_report_shows_the_recursive_forms_and_their_operation_counts",
        "tests/output/test_report_dynamics.py::test_report_without_trajectory_and_with_other_gravity",
        "tests/project/test_benchmark.py::test_benchmark_quick_mode_writes_the_report",
        "tests/symbolic/test_model_against_oracles.py::test_pinocchio_max_difference_report",
    }
)


def pytest_collection_modifyitems(items):
    """Mark the tests of :data:`SLOW` ``slow``."""
    for item in items:
        if item.nodeid.split("[", 1)[0] in SLOW:
            item.add_marker(pytest.mark.slow)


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


@pytest.fixture
def kernel_cache(tmp_path_factory, monkeypatch):
    """One private folder of compiled kernels for the whole test session (so
    each model compiles once), and no thread count from the environment."""
    folder = tmp_path_factory.getbasetemp() / "kinerr-kernel-cache"
    folder.mkdir(mode=0o700, exist_ok=True)
    monkeypatch.setenv("KINERR_CACHE_DIR", str(folder))
    monkeypatch.delenv("KINERR_THREADS", raising=False)
    return folder
