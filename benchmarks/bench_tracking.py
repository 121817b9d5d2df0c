"""The tracker on seeded simulated motion: accuracy against the per-frame poses, consistency
(NEES), recovery after drop-outs, divergence, and how long a wrong ambiguity branch lives.

Run: .venv/bin/python benchmarks/bench_tracking.py [--minutes 10] [--rate 30] [--seed 0]

Three recordings (vlcpose.sim.record) at `--rate` frames per second, `--minutes` each, with a 5 s
drop-out every two minutes: a person walking with a phone (Table II camera, 60 x 20 cm panel,
0.5 px), a ground robot (the same panel, 0.2 px), and a walker seeing a 40 x 20 cm panel tilted
30 degrees at 1.5 px, where the solver finds a fifth of the frames ambiguous. Each is tracked by the filter with and without the
IMU (gyroscope and gravity) and smoothed. Needs SciPy (the test extras) for the chi-square band.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.stats import chi2

from vlcpose import Luminaire
from vlcpose import rotation as rot
from vlcpose.sim import record, solve_recording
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


def _recordings(minutes: float, rate: float, seed: int):
    seconds = 60 * minutes
    dropouts = tuple((start, start + DROPOUT_SECONDS) for start in np.arange(60.0, seconds, 120.0))
    tilted = Luminaire.rectangle(0.4, 0.2, (2.5, 2.5, 3.0), 30.0, (0.0, 1.0, 0.0))
    return [
        ("walking", record("walking", seconds, rate, seed, sigma_px=0.5, dropouts=dropouts), dropouts),
        ("robot", record("robot", seconds, rate, seed + 1, sigma_px=0.2, dropouts=dropouts), dropouts),
        ("walking, small tilted panel", record("walking", seconds, rate, seed + 2, sigma_px=1.5, dropouts=dropouts,
                                               luminaire=tilted), dropouts),
    ]


def _rms(values) -> float:
    values = np.asarray(values)
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def _recovery(times, error, dropouts, threshold):
    """Seconds from the end of each drop-out until the error has stayed below `threshold` for
    SETTLED_SECONDS (NaN: never within the recording)."""
    out = []
    for _, end in dropouts:
        after = np.flatnonzero(times >= end)
        recovered = np.nan
        for k in after:
            window = (times >= times[k]) & (times < times[k] + SETTLED_SECONDS)
            if times[k] + SETTLED_SECONDS > times[-1]:
                break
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


def _spans(flags, times):
    """Durations (s) of the runs of consecutive true `flags`."""
    edges = np.diff(np.concatenate(([0], flags.astype(int), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return np.array([times[e - 1] - times[s] + (times[1] - times[0]) for s, e in zip(starts, ends)])


def _report(name, recording, result, dropouts):
    truth = recording.poses
    solved = np.isin(result.status, ("ok", "ambiguous"))
    per_frame = np.linalg.norm(result.pose.position - truth.position, axis=1)
    frame_rms = _rms(per_frame[result.ok])
    frame_nees = nees(result.pose[result.ok], result.covariance[result.ok], truth[result.ok])
    print(f"\n== {name}: {len(recording)} frames at {1 / (recording.times[1] - recording.times[0]):g} Hz,"
          f" {recording.visible.mean():.1%} in view; solver: {solved.mean():.1%} with a pose,"
          f" {np.mean(result.status == 'ambiguous'):.2%} ambiguous, {np.mean(result.ok):.1%} ok")
    print(f"   per-frame (ok frames): position RMS {100 * frame_rms:.2f} cm, rotation RMS"
          f" {np.degrees(_rms(rot.angle_between(result.pose.rotation[result.ok], truth.rotation[result.ok]))):.3f} deg,"
          f" NEES mean {np.nanmean(frame_nees):.2f}")
    # Ambiguous frames whose first pose is the wrong branch: what a user of result.pose would get.
    print(f"   per-frame, every frame with a pose (result.pose as given): position RMS"
          f" {100 * _rms(per_frame[solved]):.2f} cm")
    for label, imu, smooth in (("filter", False, False), ("filter+IMU", True, False), ("smoother+IMU", True, True)):
        started = time.perf_counter()
        out = track(recording.times, result, gyro=recording.gyro if imu else None,
                    gravity=recording.gravity if imu else None, smooth=smooth)
        seconds = time.perf_counter() - started
        running = out.status != "waiting"
        error = np.linalg.norm(out.poses.position - truth.position, axis=1)
        angle = rot.angle_between(out.poses.rotation, truth.rotation)
        scores = nees(out.poses[running], out.covariances[running], truth[running])
        count = int(np.isfinite(scores).sum())
        low, high = chi2.ppf([0.025, 0.975], 6 * count) / count
        seen = running & solved
        recovery = _recovery(recording.times, error, dropouts, RECOVERED_RMS * frame_rms)
        blocks = _block_means(recording.times[running], scores)
        slowest = np.nanmax(recovery) if np.isfinite(recovery).any() else float("nan")
        multiple = _spans(out.hypotheses > 1, recording.times)
        print(f"   {label:13s} position RMS {100 * _rms(error[seen]):.2f} cm (frames with a pose),"
              f" {100 * _rms(error[running & ~solved]):.2f} cm (without), max {100 * np.nanmax(error[seen]):.1f} cm"
              f" (frames with a pose);"
              f" rotation RMS {np.degrees(_rms(angle[seen])):.3f} deg")
        half = 1.96 * blocks.std(ddof=1) / np.sqrt(blocks.size)
        print(f"   {'':13s} NEES mean {np.nanmean(scores):.2f} +- {half:.2f} (95 %, {blocks.size} blocks of"
              f" {BLOCK_SECONDS:g} s; chi-square band for independent frames [{low:.2f}, {high:.2f}]), median"
              f" {np.nanmedian(scores):.2f} (chi-square 6: 5.35);"
              f" recovery after {len(dropouts)} drop-outs of {DROPOUT_SECONDS:g} s: max {slowest:.2f} s"
              f" ({np.isnan(recovery).sum()} never);"
              f" rejected {np.mean(out.status == 'rejected'):.2%}, restarts {int(np.sum(out.status == 'restarted'))};"
              f" {seconds:.1f} s")
        print(f"   {'':13s} two hypotheses alive: {multiple.size} times, longest {multiple.max(initial=0):.2f} s,"
              f" total {multiple.sum():.2f} s")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"Tracker defaults: {Tracker()}")
    for name, recording, dropouts in _recordings(args.minutes, args.rate, args.seed):
        result = solve_recording(recording)
        _report(name, recording, result, dropouts)


if __name__ == "__main__":
    main()
