"""The tracker on seeded simulated motion: accuracy against the per-frame poses, consistency
(NEES), ambiguity (how long wrong branches lived, how many frames were reported ambiguous),
recovery after drop-outs, over one seed or many.

Run: .venv/bin/python benchmarks/bench_tracking.py [--minutes 2] [--rate 30] [--seed 7 | --seeds 0-9]
[--recording tilted]

Three recordings (vlcpose.sim.record) at `--rate` frames per second, `--minutes` each, with a 5 s
drop-out every two minutes (from the first minute): a person walking with a phone (Table II
camera, 60 x 20 cm panel, 0.5 px), a ground robot (the same panel, 0.2 px), and a walker seeing a
40 x 20 cm panel tilted 30 degrees at 1.5 px, where the solver finds about a quarter of the frames
ambiguous. Each is tracked by the filter and the smoother, without and with the IMU (gyroscope
and gravity); the ambiguous frames' second poses are taken at their own covariance
(`vlcpose.sim.alternative_covariances`).

Per tracker: the position RMS over the frames with a pose (the solver's "ok" or "ambiguous")
where the tracker is confident (status neither "ambiguous" nor "lost": what it vouches for, as
the per-frame RMS is over the solver's "ok" frames), the same over every frame with a pose
(the likeliest hypothesis where it is ambiguous), the largest error where it is confident, the
NEES mean over every frame from the start with its 95 % interval from blocks of 10 s, the frames
reported "ambiguous", and the wrong branches: the longest run of frames with a second hypothesis
alive, and the longest run where the reported pose was the wrong one (farther from the truth than
the alternative). The checks of issue 38: RMS <= the per-frame "ok" RMS, max <= 6 times it, NEES
mean <= 7.5. With --seeds, a table over the seeds ends the output: each figure at its worst seed.
Needs SciPy (the test extras) for the chi-square band.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.stats import chi2

from vlcpose import Luminaire
from vlcpose.sim import alternative_covariances, record, solve_recording
from vlcpose.tracking import Tracker, nees, track

DROPOUT_SECONDS = 5.0
# The recovery clock stops once the filtered position error has stayed within RECOVERED_RMS
# times the per-frame solver's position RMS for SETTLED_SECONDS.
SETTLED_SECONDS = 1.0
RECOVERED_RMS = 3.0
# The NEES mean's confidence interval is taken from the means of blocks this long: a filter's
# errors are correlated from frame to frame, so the chi-square band of T independent frames
# (printed beside) is far too narrow for it.
BLOCK_SECONDS = 10.0
# Issue 38's bounds: a tracker's RMS at most the per-frame one, its max at most MAX_RATIO times
# it, its NEES mean at most NEES_BOUND (6 degrees of freedom).
MAX_RATIO = 6.0
NEES_BOUND = 7.5
TRACKERS = (
    ("filter", False, False),
    ("smoother", False, True),
    ("filter+IMU", True, False),
    ("smoother+IMU", True, True),
)
UNCONFIDENT = ("ambiguous", "lost", "waiting")


# The recordings by the short name `--recording` takes.
RECORDINGS = {"walking": "walking", "robot": "robot", "tilted": "walking, small tilted panel"}


def _recordings(minutes: float, rate: float, seed: int, only=None):
    """The recordings of one seed, [(name, recording, dropouts)]; `only`: one short name of
    RECORDINGS (None: all three), each recording made only when asked for."""
    seconds = 60 * minutes
    dropouts = tuple((start, start + DROPOUT_SECONDS) for start in np.arange(60.0, seconds, 120.0))
    tilted = Luminaire.rectangle(0.4, 0.2, (2.5, 2.5, 3.0), 30.0, (0.0, 1.0, 0.0))
    makers = {
        "walking": lambda: record("walking", seconds, rate, seed, sigma_px=0.5, dropouts=dropouts),
        "robot": lambda: record("robot", seconds, rate, seed + 1, sigma_px=0.2, dropouts=dropouts),
        "tilted": lambda: record("walking", seconds, rate, seed + 2, sigma_px=1.5, dropouts=dropouts, luminaire=tilted),
    }
    return [(RECORDINGS[short], make(), dropouts) for short, make in makers.items() if only in (None, short)]


def _rms(values) -> float:
    values = np.asarray(values)
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def _recovery(times, error, dropouts, threshold):
    """Seconds from the end of each drop-out until the error has stayed below `threshold` for
    SETTLED_SECONDS (NaN: never within the recording)."""
    out = []
    for _, end in dropouts:
        recovered = np.nan
        for k in np.flatnonzero(times >= end):
            if times[k] + SETTLED_SECONDS > times[-1]:
                break
            window = (times >= times[k]) & (times < times[k] + SETTLED_SECONDS)
            if (error[window] < threshold).all():
                recovered = times[k] - end
                break
        out.append(recovered)
    return np.array(out)


def _block_means(times, scores):
    """The mean of `scores` over each BLOCK_SECONDS of `times`."""
    block = ((times - times[0]) // BLOCK_SECONDS).astype(int)
    valid = np.isfinite(scores)
    sums = np.bincount(block[valid], scores[valid])
    counts = np.bincount(block[valid])
    return sums[counts > 0] / counts[counts > 0]


def _longest(flags, times) -> float:
    """The longest run of consecutive true `flags`, s."""
    edges = np.diff(np.concatenate(([0], flags.astype(int), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    step = times[1] - times[0]
    return max((float(times[e - 1] - times[s] + step) for s, e in zip(starts, ends)), default=0.0)


def _score(recording, result, out, frame_rms, dropouts) -> dict:
    truth = recording.poses
    solved = np.isin(result.status, ("ok", "ambiguous"))
    running = out.status != "waiting"
    confident = solved & ~np.isin(out.status, UNCONFIDENT)
    error = np.linalg.norm(out.poses.position - truth.position, axis=1)
    other = np.linalg.norm(out.alternatives.position - truth.position, axis=1)
    scores = nees(out.poses[running], out.covariances[running], truth[running])
    blocks = _block_means(recording.times[running], scores)
    count = int(np.isfinite(scores).sum())
    recovery = _recovery(recording.times, error, dropouts, RECOVERED_RMS * frame_rms)
    return {
        "rms": _rms(error[confident]),
        "rms_all": _rms(error[solved & running]),
        "max": float(np.nanmax(error[confident])) if confident.any() else float("nan"),
        "nees": float(np.nanmean(scores)),
        "half": float(1.96 * blocks.std(ddof=1) / np.sqrt(blocks.size)),
        "blocks": blocks.size,
        "band": chi2.ppf([0.025, 0.975], 6 * count) / count,
        "median": float(np.nanmedian(scores)),
        "ambiguous": int(np.sum(out.status == "ambiguous")),
        "lost": int(np.sum(out.status == "lost")),
        "branch": _longest(out.hypotheses > 1, recording.times),
        "branch_total": float(np.mean(out.hypotheses > 1)),
        "wrong": _longest(other < error, recording.times),
        "recovery": float(np.nanmax(recovery)) if np.isfinite(recovery).any() else float("nan"),
        "restarts": int(np.sum(out.status == "restarted")),
    }


def _run(minutes, rate, seed, only=None) -> dict:
    """Every recording (or the one named `only`) and tracker at one seed: {(recording, tracker):
    score}, printed."""
    table = {}
    for name, recording, dropouts in _recordings(minutes, rate, seed, only):
        result = solve_recording(recording)
        second = alternative_covariances(recording, result)
        truth = recording.poses
        error = np.linalg.norm(result.pose.position - truth.position, axis=1)
        frame_rms = _rms(error[result.ok])
        frame_nees = nees(result.pose[result.ok], result.covariance[result.ok], truth[result.ok])
        solved = np.isin(result.status, ("ok", "ambiguous"))
        print(
            f"\n== seed {seed}, {name}: {len(recording)} frames at {rate:g} Hz, {recording.visible.mean():.1%} in"
            f" view; solver: {solved.mean():.1%} with a pose, {np.mean(result.status == 'ambiguous'):.2%}"
            f" ambiguous, {np.mean(result.ok):.1%} ok; per-frame (ok frames) position RMS {100 * frame_rms:.2f} cm,"
            f" max {100 * np.max(error[result.ok]):.1f} cm,"
            f" NEES mean {np.nanmean(frame_nees):.2f}; result.pose of every frame with one:"
            f" {100 * _rms(error[solved]):.2f} cm"
        )
        frame_blocks = _block_means(recording.times[result.ok], frame_nees)
        table[name, "per-frame"] = {
            "rms": frame_rms,
            "max": float(np.max(error[result.ok])),
            "nees": float(np.nanmean(frame_nees)),
            "half": float(1.96 * frame_blocks.std(ddof=1) / np.sqrt(frame_blocks.size)),
            "ambiguous": int(np.sum(result.status == "ambiguous")),
        }
        for label, imu, smooth in TRACKERS:
            started = time.perf_counter()
            out = track(
                recording.times,
                result,
                gyro=recording.gyro if imu else None,
                gravity=recording.gravity if imu else None,
                smooth=smooth,
                alternative_covariances=second,
            )
            seconds = time.perf_counter() - started
            s = _score(recording, result, out, frame_rms, dropouts)
            s["pass"] = s["rms"] <= frame_rms and s["max"] <= MAX_RATIO * frame_rms and s["nees"] <= NEES_BOUND
            s["frame_rms"] = frame_rms
            table[name, label] = s
            print(
                f"   {label:13s} RMS {100 * s['rms']:.2f} cm confident ({100 * s['rms_all']:.2f} every frame with a"
                f" pose), max {100 * s['max']:.1f} cm ({s['max'] / frame_rms:.1f} x per-frame); NEES mean"
                f" {s['nees']:.2f} +- {s['half']:.2f} (95 %, {s['blocks']} blocks of {BLOCK_SECONDS:g} s;"
                f" independent frames' band [{s['band'][0]:.2f}, {s['band'][1]:.2f}]), median {s['median']:.2f};"
                f" {s['ambiguous']} frames ambiguous, {s['lost']} lost; second branch alive longest"
                f" {s['branch']:.2f} s ({100 * s['branch_total']:.1f} % of frames), wrong branch reported longest"
                f" {s['wrong']:.2f} s; recovery after drop-outs max {s['recovery']:.2f} s; restarts"
                f" {s['restarts']}; {'PASS' if s['pass'] else 'FAIL'}; {seconds:.1f} s"
            )
    return table


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        low, _, high = part.partition("-")
        out += list(range(int(low), int(high or low) + 1))
    return out


def _summary(tables: dict) -> None:
    """The table over seeds: each figure at its worst seed."""
    seeds = sorted(tables)
    names = [name for name, kind in tables[seeds[0]] if kind == "per-frame"]
    print(
        f"\n## Over seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} seeds): each figure at its worst seed"
        f" (RMS and max as ratios to that seed's per-frame ok RMS)\n"
    )
    print(
        "| recording | tracker | per-frame ok RMS (range) | RMS / per-frame (worst) | max / per-frame (worst) |"
        " NEES mean (worst, +- its 95 % block interval) | frames ambiguous (most) | second branch alive"
        " (longest) | wrong branch reported (longest) | seeds passing |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        frame = [tables[s][name, "per-frame"]["rms"] for s in seeds]
        # The solver's own "ok" frames against the same bounds: what the trackers are fed.
        own = [tables[s][name, "per-frame"] for s in seeds]
        worst_own = max(own, key=lambda r: r["nees"])
        print(
            f"| {name} | per-frame ok | {100 * min(frame):.2f}-{100 * max(frame):.2f} cm | 1.00 |"
            f" {max(r['max'] / r['rms'] for r in own):.2f} | {worst_own['nees']:.2f} +- {worst_own['half']:.2f} |"
            f" {max(r['ambiguous'] for r in own)} (solver) | - | - |"
            f" {sum(r['max'] <= MAX_RATIO * r['rms'] and r['nees'] <= NEES_BOUND for r in own)} of {len(own)} |"
        )
        for label, _, _ in TRACKERS:
            rows = [tables[s][name, label] for s in seeds]
            ratio = [r["rms"] / r["frame_rms"] for r in rows]
            worst_nees = max(rows, key=lambda r: r["nees"])
            print(
                f"| {name} | {label} | {100 * min(frame):.2f}-{100 * max(frame):.2f} cm | {max(ratio):.2f} |"
                f" {max(r['max'] / r['frame_rms'] for r in rows):.2f} | {worst_nees['nees']:.2f} +-"
                f" {worst_nees['half']:.2f} | {max(r['ambiguous'] for r in rows)} |"
                f" {max(r['branch'] for r in rows):.2f} s | {max(r['wrong'] for r in rows):.2f} s |"
                f" {sum(r['pass'] for r in rows)} of {len(rows)} |"
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=2.0)
    parser.add_argument("--rate", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=None, help="one seed (default 0)")
    parser.add_argument(
        "--seeds",
        type=_seeds,
        default=None,
        help="several seeds, e.g. 0-9 or 0,3,5-7: each printed, then a table over them",
    )
    parser.add_argument(
        "--recording", choices=sorted(RECORDINGS), default=None, help="one recording only (default: all three)"
    )
    args = parser.parse_args()
    if args.seed is not None and args.seeds is not None:
        parser.error("argument --seeds: not with --seed")
    seeds = args.seeds or [0 if args.seed is None else args.seed]
    print(f"Tracker defaults: {Tracker()}")
    tables = {seed: _run(args.minutes, args.rate, seed, args.recording) for seed in seeds}
    if len(seeds) > 1:
        _summary(tables)


if __name__ == "__main__":
    main()
