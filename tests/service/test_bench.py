"""benchmarks/bench_service.py, small: its load gets every pose right, its burst gets 503s with
Retry-After, nothing is lost (slow tier: it renders, starts a service and sends ~50 requests)."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_service.py"


@pytest.mark.slow
def test_the_load_benchmark_answers_every_request_right():
    run = subprocess.run(
        [
            sys.executable,
            str(BENCH),
            "--requests",
            "30",
            "--clients",
            "3",
            "--photos",
            "3",
            "--workers",
            "1",
            "--queue",
            "2",
            "--burst",
            "12",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    lines = run.stdout.splitlines()
    assert "load statuses: 200: 30; wrong answers 0; lost 0" in lines
    burst = next(line for line in lines if line.startswith("burst: 12 requests at once"))
    assert "503: " in burst and "200: " in burst
    assert "burst: wrong answers 0; 503 without Retry-After 0; lost 0; solver processes replaced 0" in lines
    assert lines[-1] == "PASS: every request answered, none wrong"
