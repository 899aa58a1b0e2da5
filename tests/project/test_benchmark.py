"""The benchmark runs (quick mode) so that it cannot rot; its numbers are not asserted."""

import json
import subprocess
import sys

import pytest
from helpers import ROOT


@pytest.mark.slow
def test_benchmark_quick_mode_writes_the_report(tmp_path):
    target = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--json", str(target)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "targets" in proc.stdout
    assert "C reference" in proc.stdout
    report = json.loads(target.read_text())
    assert set(report) >= {"machine", "robots"}
    assert set(report["robots"]) == {"fanuc-lr-mate-100ib", "puma-560", "franka-panda"}
    for row in report["robots"].values():
        assert set(row["derive_s"]) >= {"kinerr_cold", "kinerr_warm", "naive"}
        assert set(row["eval_ns_per_config"]) >= {"kinerr", "pinocchio", "c_reference"}
        assert set(row["ops_after_cse"]) == {"kinerr", "naive"}
        assert all(v > 0 for v in row["derive_s"].values())
        assert all(v > 0 for v in row["eval_ns_per_config"].values())
        assert row["ops_after_cse"]["kinerr"] > 0
        assert row["ops_after_cse"]["naive"] > 0
        assert set(row["ratios"]) >= {"eval_kinerr/c_reference", "eval_kinerr/pinocchio", "derive_kinerr_warm/naive"}
    assert "SIMD limit" in proc.stdout
    speed = report["speed"]["robots"]
    assert set(speed) == {"fanuc-lr-mate-100ib", "puma-560", "franka-panda"}
    for row in speed.values():
        assert set(row["ns_per_config"]) >= {"c_reference", "simd_limit", "kinerr_one_core", "kinerr_all_cores"}
        assert all(v > 0 for v in row["ns_per_config"].values())
        assert max(row["agreement"].values()) < 1e-12
        assert row["monte_carlo"]["all_cores_s"] > 0
