"""Measurement and poses files in their own units (m, rad), converted once as they are read;
joint values past a limit accepted with one note; a common position sigma."""

import math
import warnings

import numpy as np
import pytest

from kinerr.analysis.calibration import measurements_csv, measurements_from_csv_text, poses_from_csv_text
from kinerr.analysis.calibration.measurements import FileUnits, read_measurements, read_poses
from kinerr.errors import KinerrError, KinerrNote
from kinerr.robot import robot_from_toml_text

# A revolute, a prismatic and a revolute joint: every kind of column converts.
RPR = """
name = "rpr"
[[joints]]
type = "revolute"
axis = "z"
limits = [-90, 90]
[[joints]]
type = "prismatic"
axis = "x"
origin = [0, 0, 100]
limits = [0, 500]
[[joints]]
type = "revolute"
axis = "y"
origin = [50, 0, 0]
[example]
q = [0, 100, 0]
"""


@pytest.fixture(scope="module")
def rpr():
    return robot_from_toml_text(RPR, "rpr.toml")


def _rows():
    rng = np.random.default_rng(5)
    q = np.column_stack([rng.uniform(-80, 80, 8), rng.uniform(10, 490, 8), rng.uniform(-170, 170, 8)])
    return q, rng.normal(0, 800, (8, 3)), rng.normal(0, 40, (8, 3)), rng.uniform(0.01, 0.05, 8)


def test_metres_and_radians_read_as_the_mm_and_deg_file(rpr):
    q, p, r, s = _rows()
    mm = measurements_from_csv_text(measurements_csv(q, p, r, s), rpr, "mm.csv")
    si = FileUnits("m", "rad")
    text = measurements_csv(q, p, r, s, units=si, robot=rpr)
    first = text.splitlines()[1]
    cells = [float(v) for v in first.split(",")]
    # the file really is in m and rad: q1 rad, q2 m, q3 rad, x..z m, rx..rz rad, sigma m
    assert cells[:3] == pytest.approx([math.radians(q[0, 0]), q[0, 1] / 1000, math.radians(q[0, 2])], rel=1e-15)
    assert cells[3:6] == pytest.approx(p[0] / 1000, rel=1e-15)
    assert cells[6:9] == pytest.approx(np.radians(r[0]), rel=1e-15)
    assert cells[9] == pytest.approx(s[0] / 1000, rel=1e-15)
    back = measurements_from_csv_text(text, rpr, "si.csv", units="m", joint_units="rad")
    for a, b in ((mm.q, back.q), (mm.position, back.position), (mm.rotation, back.rotation), (mm.sigma, back.sigma)):
        np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(
        poses_from_csv_text(text, rpr, "si.csv", units="m", joint_units="rad"), mm.q, rtol=1e-14, atol=1e-12
    )


def test_units_on_the_file_readers(rpr, tmp_path):
    q, p, _, _ = _rows()
    path = tmp_path / "si.csv"
    path.write_text(measurements_csv(q, p, units=FileUnits("m", "rad"), robot=rpr))
    np.testing.assert_allclose(read_measurements(path, rpr, "m", "rad").position, p, rtol=1e-14)
    np.testing.assert_allclose(read_poses(path, rpr, "m", "rad"), q, rtol=1e-14)
    # the mm, deg default reads the same file a thousandth and 1/57.3 as large
    np.testing.assert_allclose(read_poses(path, rpr)[:, 1], q[:, 1] / 1000, rtol=1e-14)


@pytest.mark.parametrize(("units", "joint_units", "message"), [("km", "deg", "m or mm"), ("mm", "grad", "rad or deg")])
def test_other_units_are_refused(rpr, units, joint_units, message):
    q, p, _, _ = _rows()
    with pytest.raises(KinerrError, match=message):
        measurements_from_csv_text(measurements_csv(q, p), rpr, units=units, joint_units=joint_units)
    with pytest.raises(KinerrError, match=message):
        FileUnits(units, joint_units)


def test_a_sigma_in_metres_must_be_positive_and_names_its_unit(rpr):
    text = "q1,q2,q3,x,y,z,sigma\n1,20,3,0.1,0.2,0.3,0\n"
    with pytest.raises(KinerrError, match="line 2, column sigma: 0 m is not positive"):
        measurements_from_csv_text(text, rpr, units="m")


def test_joint_values_past_a_limit_are_accepted_with_one_note(rpr):
    q, p, _, _ = _rows()
    q[2, 0] = 90.18  # 0.18 deg past the upper limit of q1
    q[5, 1] = -0.18  # 0.18 mm past the lower limit of the prismatic q2
    q[6, 1] = 600.0
    text = measurements_csv(q, p)
    with pytest.warns(KinerrNote) as caught:
        data = measurements_from_csv_text(text, rpr, "m.csv")
    assert len(caught) == 1
    message = str(caught[0].message)
    assert message.startswith("m.csv, line 4, column q1: 90.18 deg is past the joint's limits [-90, 90] deg")
    assert "accepted as measured; 3 rows in all have a joint value past a limit" in message
    np.testing.assert_array_equal(data.q, q)  # kept as measured, not clipped
    with pytest.warns(KinerrNote, match="line 4, column q2: -0.18 mm is past"):
        poses_from_csv_text(measurements_csv(q[3:], p[3:]), rpr, "p.csv")
    # within the limits: no note at all
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        measurements_from_csv_text(measurements_csv(q[:2], p[:2]), rpr)


def test_past_a_limit_in_radians_is_judged_in_degrees(rpr):
    q, p, _, _ = _rows()
    q[0, 0] = 90.0 - 1e-9
    text = measurements_csv(q, p, units=FileUnits("mm", "rad"), robot=rpr)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        measurements_from_csv_text(text, rpr, joint_units="rad")
    q[0, 0] = 90.5
    text = measurements_csv(q, p, units=FileUnits("mm", "rad"), robot=rpr)
    with pytest.warns(KinerrNote, match=r"line 2, column q1: 90\.5 deg is past"):
        measurements_from_csv_text(text, rpr, joint_units="rad")


def test_with_sigma_sets_every_row_or_is_refused(rpr):
    q, p, _, s = _rows()
    data = measurements_from_csv_text(measurements_csv(q, p), rpr)
    assert data.sigma is None
    np.testing.assert_array_equal(data.with_sigma(0.02).sigma, np.full(8, 0.02))
    with pytest.raises(KinerrError, match="--sigma-mm: expected a value > 0 mm"):
        data.with_sigma(0.0, "--sigma-mm")
    with pytest.raises(KinerrError, match="has its own sigma column"):
        measurements_from_csv_text(measurements_csv(q, p, sigma=s), rpr).with_sigma(0.02)
