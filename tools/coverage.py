"""Line coverage of the pure-Python modules by the whole suite (docs/testing.md).

    .venv/bin/python tools/coverage.py [pytest options, e.g. -m "not slow"]

Runs the suite on every core under pytest-cov (the dev extra), on the package as installed
(the wheel `make test` built), then reports each module of tools/mutation.py's list with its
uncovered lines.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mutation import MODULES

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    extra = sys.argv[1:] if argv is None else argv
    data = ROOT / ".coverage"
    data.unlink(missing_ok=True)
    wheels = sorted((ROOT / ".venv" / "wheels").glob("vlcpose-*.whl"))
    env = dict(os.environ, COVERAGE_FILE=str(data))
    if wheels:
        env["VLCPOSE_WHEEL"] = str(wheels[-1])
    tests = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-n",
            "auto",
            "--dist",
            "worksteal",
            "--cov=vlcpose",
            "--cov-report=",
            "-p",
            "no:cacheprovider",
            *extra,
        ],
        cwd=ROOT,
        env=env,
    )
    include = ",".join(f"*/vlcpose/{module}.py" for module in MODULES)
    report = subprocess.run(
        [sys.executable, "-m", "coverage", "report", "--show-missing", f"--include={include}"], cwd=ROOT, env=env
    )
    return tests.returncode or report.returncode


if __name__ == "__main__":
    sys.exit(main())
