"""The short version of the reliability run (benchmarks/reliability.py): soak, MPC sweep, faults."""

import pytest

from benchmarks.reliability import main


@pytest.mark.slow
def test_short_soak_sweep_and_faults_pass(tmp_path):
    out = tmp_path / "reliability.md"
    assert main(["--quick", "--out", str(out), "--workers", "1"]) == 0
    text = out.read_text()
    assert "Every termination cause exercised: yes" in text and "non-finite values: 0" in text
