"""Mutation testing of the pure-Python modules, one module at a time, with the tests that cover it
(docs/testing.md).

    .venv/bin/pip install -e '.[dev]'   # or: .venv/bin/pip install mutmut  (make test's venv)
    .venv/bin/python tools/mutation.py [MODULE ...] [--work DIR] [--children N]

For each module, a scratch copy of the repository (under --work, default .mutation/) gets a
[tool.mutmut] section that mutates that module only and selects its tests, then `mutmut run`
(mutmut 3: each mutant is a process forked from one that has imported the package and run the
tests once, so the compiled solvers load once, not once a mutant). The solvers' machine code is
compiled into the repository's source tree first (`python -m vlcpose.jit.precompile`, a minute and a
half, once) and copied with it; a mutated module that compiled code can see (`_checks.py`,
`capture.py`) changes the package's source digest, so that module's run compiles again, once.
Prints, per module, the mutants killed, survived, timed out and reached by no test, and writes
them with every survivor's diff to DIR/summary.json and DIR/survivors.txt. --sample N runs a
seeded random sample of N mutants of each module instead of all (a module's thousand mutants
take an hour on 2 cores; a sample of 150 gives its survival rate to about 3 %).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Each module (its path under src/vlcpose, without .py) and the tests that cover it (under
# tests/; the photo path's tests, rewritten elsewhere, and the tests that build wheels, compile
# in subprocesses or run the firmware simulator are left out: they reach none of these modules'
# functions that the others do not), of the fast tier.
MODULES = {
    "cli/commands": [
        "cli/test_cli.py",
        "tracking/test_tracking.py",
        "paper/test_reproduce.py",
        "paper/test_demo.py",
        "locating/test_ceiling.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "vlc/test_firmware.py::test_firmware_config_prints_what_the_frame_carries",
        "vlc/test_firmware.py::test_firmware_config_reads_a_yaml_site_and_names_what_it_lacks",
        "vlc/test_firmware.py::test_firmware_config_refuses_what_the_frame_cannot_carry",
    ],
    "cli/locate": [
        "cli/test_cli.py",
        "tracking/test_tracking.py",
        "paper/test_reproduce.py",
        "paper/test_demo.py",
        "locating/test_ceiling.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "vlc/test_firmware.py::test_firmware_config_prints_what_the_frame_carries",
        "vlc/test_firmware.py::test_firmware_config_reads_a_yaml_site_and_names_what_it_lacks",
        "vlc/test_firmware.py::test_firmware_config_refuses_what_the_frame_cannot_carry",
    ],
    "cli/render": [
        "cli/test_cli.py",
        "tracking/test_tracking.py",
        "paper/test_reproduce.py",
        "paper/test_demo.py",
        "locating/test_ceiling.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "vlc/test_firmware.py::test_firmware_config_prints_what_the_frame_carries",
        "vlc/test_firmware.py::test_firmware_config_reads_a_yaml_site_and_names_what_it_lacks",
        "vlc/test_firmware.py::test_firmware_config_refuses_what_the_frame_cannot_carry",
    ],
    "cli/site": ["locating/test_ceiling.py", "cli/test_cli.py"],
    "io/captures": [
        "io/test_io.py",
        "cli/test_cli.py",
        "tracking/test_tracking.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "locating/test_ceiling.py",
    ],
    "io/cameras": [
        "io/test_io.py",
        "cli/test_cli.py",
        "tracking/test_tracking.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "locating/test_ceiling.py",
    ],
    "io/poses": [
        "io/test_io.py",
        "cli/test_cli.py",
        "tracking/test_tracking.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "locating/test_ceiling.py",
    ],
    "model/capture": ["io/test_io.py", "cli/test_cli.py", "estimation/test_robustness.py", "locating/test_frames.py"],
    "model/documents": [
        "model/test_documents.py",
        "io/test_io.py",
        "model/test_site.py",
        "estimation/test_robustness.py",
    ],
    "model/site": [
        "model/test_site.py",
        "locating/test_ceiling.py",
        "vlc/test_firmware.py::test_firmware_config_prints_what_the_frame_carries",
        "vlc/test_firmware.py::test_firmware_config_reads_a_yaml_site_and_names_what_it_lacks",
        "vlc/test_firmware.py::test_firmware_config_refuses_what_the_frame_cannot_carry",
    ],
    "locating/ceiling": ["locating/test_ceiling.py"],
    "association/panels": ["locating/test_ceiling.py"],
    "locating/frames": [
        "locating/test_frames.py",
        "cli/test_cli.py",
        "tracking/test_tracking.py",
        "estimation/test_robustness.py",
        "paper/test_demo.py",
    ],
    "association/order": [
        "association/test_order.py",
        "cli/test_cli.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "paper/test_demo.py",
        "tracking/test_tracking.py",
    ],
    "association/transmitter": [
        "association/test_transmitter.py",
        "cli/test_cli.py",
        "estimation/test_robustness.py",
        "locating/test_frames.py",
        "paper/test_demo.py",
        "tracking/test_tracking.py",
    ],
    "tracking/bank": ["tracking/test_tracking.py", "tracking/test_tracking_hypotheses.py", "sim/test_motion.py"],
    "tracking/inputs": ["tracking/test_tracking.py", "tracking/test_tracking_hypotheses.py", "sim/test_motion.py"],
    "tracking/model": ["tracking/test_tracking.py", "tracking/test_tracking_hypotheses.py", "sim/test_motion.py"],
    "tracking/sequence": ["tracking/test_tracking.py", "tracking/test_tracking_hypotheses.py", "sim/test_motion.py"],
    "tracking/smoother": ["tracking/test_tracking.py", "tracking/test_tracking_hypotheses.py", "sim/test_motion.py"],
    "tracking/state": ["tracking/test_tracking.py", "tracking/test_tracking_hypotheses.py", "sim/test_motion.py"],
    "tracking/metrics": ["tracking/test_tracking.py", "tracking/test_tracking_hypotheses.py", "sim/test_motion.py"],
    "status": ["solvers/optim/test_ml.py", "estimation/test_solving.py"],
    "checks": [
        "test_checks.py",
        "estimation/test_robustness.py",
        "estimation/test_solving.py",
        "model/test_camera.py",
        "model/test_pose.py",
        "model/test_luminaire.py",
        "tracking/test_tracking.py",
        "estimation/test_priors.py",
    ],
}
# The fast tier only (make test's): a slow test would be run again for every mutant it reaches.
# By name too, for a tree from before the marker (the baseline of docs/testing.md).
SLOW = [
    "tests/jit/test_precompile.py::test_the_wheel_carries_compiled_solvers_and_runs_the_demo_in_a_fresh_venv_without_"
    "compiling",
    "tests/locating/test_frames.py::test_full_frame_point_leds_static_and_through_a_video",
    "tests/locating/test_frames.py::test_full_frame_panel_moving",
    "tests/locating/test_frames.py::test_frames_without_the_luminaire_get_no_pose_and_the_rest_are_located",
    "tests/locating/test_frames.py::test_occluded_corner_is_recovered_from_its_edges",
    "tests/cli/test_cli.py::test_render_then_locate_needs_no_other_flag",
    "tests/paper/test_demo.py::test_demo_prints_the_error_and_draws_its_figure",
]
PYTEST_ARGS = [
    "-p",
    "no:xdist",
    "-p",
    "no:cacheprovider",
    "-m",
    "not slow",
    *(a for t in SLOW for a in ("--deselect", t)),
]
STATUS = {
    1: "killed",
    3: "killed",
    0: "survived",
    5: "no tests",
    33: "no tests",
    36: "timeout",
    24: "timeout",
    -24: "timeout",
    152: "timeout",
    255: "timeout",
    None: "not checked",
}


def _precompiled(source: Path) -> None:
    """The solvers compiled into `source`'s tree (their cache beside the sources), once."""
    stamp = source / "src" / "vlcpose" / "__pycache__"
    if not any(stamp.glob("*.nbi")):
        env = dict(os.environ, PYTHONPATH=str(source / "src"))
        subprocess.run([sys.executable, "-m", "vlcpose.jit.precompile"], env=env, check=True)


def _scratch(source: Path, work: Path, module: str) -> Path:
    """A copy of the repository's tracked files (and the compiled cache) configured for `module`."""
    target = work / module
    shutil.rmtree(target, ignore_errors=True)
    files = subprocess.run(["git", "ls-files"], cwd=source, capture_output=True, text=True, check=True).stdout.split()
    for name in files:
        (target / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source / name, target / name)
    for cache in (source / "src").rglob("__pycache__"):
        shutil.copytree(cache, target / cache.relative_to(source), dirs_exist_ok=True)
    selection = [f"tests/{name}" for name in MODULES[module]]
    config = (
        f'\n[tool.mutmut]\nsource_paths = ["src/vlcpose"]\nonly_mutate = ["src/vlcpose/{module}.py"]\n'
        f"pytest_add_cli_args_test_selection = {json.dumps(selection)}\n"
        f"pytest_add_cli_args = {json.dumps(PYTEST_ARGS)}\n"
    )
    with open(target / "pyproject.toml", "a") as handle:
        handle.write(config)
    return target


def _meta(target: Path, module: str) -> dict:
    return json.loads((target / "mutants" / "src" / "vlcpose" / f"{module}.py.meta").read_text())


def _run(mutmut: Path, target: Path, children: int, names=(), env=None) -> None:
    with open(target / "mutmut.log", "a") as log:
        subprocess.run(
            [str(mutmut), "run", "--max-children", str(children), *names],
            cwd=target,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            check=False,
        )


def _results(target: Path, module: str, sample=None) -> dict:
    codes = _meta(target, module)["exit_code_by_key"]
    if sample is not None:
        codes = {name: codes[name] for name in sample}
    counts: dict[str, int] = {}
    for code in codes.values():
        counts[STATUS.get(code, "suspicious")] = counts.get(STATUS.get(code, "suspicious"), 0) + 1
    survivors = sorted(name for name, code in codes.items() if STATUS.get(code) in ("survived", "no tests"))
    return {"total": len(codes), **counts, "survivors": survivors, "sampled": sample is not None}


def _diff(target: Path, name: str) -> str:
    mutmut = Path(sys.executable).parent / "mutmut"
    return subprocess.run([str(mutmut), "show", name], cwd=target, capture_output=True, text=True).stdout


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", metavar="MODULE", help=f"of {', '.join(MODULES)} (default all)")
    parser.add_argument("--source", type=Path, default=ROOT, help="the repository to mutate (default this one)")
    parser.add_argument("--work", type=Path, default=ROOT / ".mutation", help="scratch folder (default .mutation/)")
    parser.add_argument("--children", type=int, default=2, help="mutants run at once (default 2)")
    parser.add_argument(
        "--sample", type=int, metavar="N", help="run a random sample of N of each module's mutants (--seed), not all"
    )
    parser.add_argument("--seed", type=int, default=0, help="the sample's seed (default 0)")
    args = parser.parse_args(argv)
    unknown = set(args.modules) - set(MODULES)
    if unknown:
        parser.error(f"unknown module(s) {', '.join(sorted(unknown))}: choose from {', '.join(MODULES)}")
    args.modules = args.modules or list(MODULES)
    source = args.source.resolve()
    tomllib.loads((source / "pyproject.toml").read_text())  # a broken config fails here, not per module
    _precompiled(source)
    args.work.mkdir(parents=True, exist_ok=True)
    summary_path = args.work / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    mutmut = Path(sys.executable).parent / "mutmut"
    env = dict(os.environ, CI="true")  # Hypothesis's derandomised profile: each run tries the same examples
    for module in args.modules:
        target = _scratch(source, args.work, module)
        sample = None
        if args.sample:
            # A name that matches no mutant: mutmut makes the mutants and runs the tests once,
            # then stops; the sample is drawn from the mutants it made.
            _run(mutmut, target, args.children, ["none-such-mutant"], env)
            names = sorted(_meta(target, module)["exit_code_by_key"])
            sample = sorted(random.Random(f"{args.seed} {module}").sample(names, min(args.sample, len(names))))
            _run(mutmut, target, args.children, sample, env)
        else:
            _run(mutmut, target, args.children, env=env)
        result = _results(target, module, sample)
        result["diffs"] = {name: _diff(target, name) for name in result["survivors"]}
        summary[module] = result
        summary_path.write_text(json.dumps(summary, indent=1))
        killed = result.get("killed", 0) + result.get("timeout", 0)
        print(
            f"{module:12s} {result['total']:4d} {'sampled ' if sample else ''}mutants: {killed} killed"
            f" ({result.get('timeout', 0)} by timeout),"
            f" {result.get('survived', 0)} survived, {result.get('no tests', 0)} reached by no test",
            flush=True,
        )
    with open(args.work / "survivors.txt", "w") as handle:
        for result in summary.values():
            handle.writelines(result["diffs"][name] + "\n" for name in result["survivors"])
    total = sum(r["total"] for r in summary.values())
    alive = sum(r.get("survived", 0) + r.get("no tests", 0) for r in summary.values())
    print(f"all: {total} mutants, {alive} not killed ({alive / max(total, 1):.1%})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
