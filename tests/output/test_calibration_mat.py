"""The calibration result as a MATLAB file (kinerr.output.calibration_mat): written by
``calibrate --save RESULT.mat``, read back by ``show`` and ``report --calibration`` as the JSON
result is, its variables the record's numbers, and a file changed behind the record refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers.cli import fails, run
from scipy.io import loadmat, savemat

from kinerr.output.calibration_report import read_calibration_result


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mat")
    m = folder / "m.csv"
    from kinerr.cli import main

    assert main(["simulate-measurements", "ur5", "--poses", "30", "--seed", "4", "--noise", "0.01", "-o", str(m)]) == 0
    assert main(["calibrate", "ur5", str(m), "--save", str(folder / "c.json"), "-q"]) == 0
    assert main(["calibrate", "ur5", str(m), "--save", str(folder / "c.mat"), "-q"]) == 0
    return folder


def test_the_mat_file_holds_the_json_result_and_its_numbers(saved):
    record = json.loads((saved / "c.json").read_text())
    data = loadmat(saved / "c.mat")
    assert json.loads(str(data["kinerr_calibration"][0])) == record
    names = [str(c[0]) for c in data["error_names"].ravel()]
    assert names == list(record["errors"])
    values = data["error_values"].ravel()
    assert values.tolist() == [record["errors"][k]["value"] for k in names]
    std = data["error_std"].ravel()
    for k, s in zip(names, std):
        expected = record["errors"][k]["std"]
        assert np.isnan(s) if expected is None else s == expected
    assert float(data["rms_mm"]["fit_after"][0, 0].item()) == record["rms_mm"]["fit_after"]
    np.testing.assert_array_equal(data["residuals_fit_after"].ravel(), record["residuals"]["fit_after"])
    np.testing.assert_array_equal(data["base_frame"], record["base_frame"])
    assert read_calibration_result(saved / "c.mat") == read_calibration_result(saved / "c.json")


def test_show_reads_the_mat_result_as_the_json_one(saved, capsys):
    status, from_json, _ = run(capsys, "show", saved / "c.json")
    assert status == 0
    status, from_mat, _ = run(capsys, "show", saved / "c.mat")
    assert status == 0
    assert from_mat.splitlines()[1:] == from_json.splitlines()[1:]  # the first line names the file
    assert "identified" in from_mat


def test_a_mat_result_changed_behind_its_record_is_refused(saved, capsys, tmp_path):
    data = loadmat(saved / "c.mat")
    data = {k: v for k, v in data.items() if not k.startswith("__")}
    data["error_values"] = data["error_values"] + 1.0  # edited in MATLAB, the record left as it was
    changed = tmp_path / "changed.mat"
    savemat(changed, data)
    fails(capsys, "show", changed, message="disagree with kinerr_calibration")
    fails(capsys, "report", "ur5", "--calibration", changed, "-o", tmp_path / "r.html", message="disagree")
    assert not (tmp_path / "r.html").exists()


def test_a_mat_without_a_record_is_not_a_calibration_result(tmp_path, capsys):
    path = tmp_path / "other.mat"
    savemat(path, {"x": np.ones(3)})
    fails(capsys, "report", "ur5", "--calibration", path, "-o", tmp_path / "r.html", message="no variable")
