"""`vlcpose serve` under load, on 127.0.0.1 (issue 40): photo requests from concurrent clients,
then a burst over the queue's size; requests per second, latency percentiles and the count of
each status, every answer checked against the library's own, and nothing lost.

Seeded: `--photos` photos of the Luxapose rig (its beacons, the phone's focal length and row
time on a 1600 x 1600 crop of its sensor, 2.5-3.5 m below, within 8 degrees of straight up)
rendered by `vlcpose render --beacons` with `--seed`, each located once by the library in this
process (`vlcpose.io.read_photo`, `vlcpose.locate_image`): an answer of the service is right
when its status, position, rotation and covariance are those, to the bit.

The peer is the library itself in as many processes side by side as the service has solver
processes, locating the same photos (`--peer` of them, before the load and after it, on a
machine shared with others whose load moves in between): photos per second, and CPU seconds a
photo. The service's CPU a request is that of its server process and its solver processes over
the load (/proc), so that its overhead is told apart from what else the machine runs.

1. Load: `--requests` photo requests (photo k % photos) from `--clients` clients at once, each on
   one kept-alive connection, as fast as answers come, stopping after `--max-seconds`. The clients
   are no more than the queue and the processes hold, so each request must get its pose (200).
2. Burst: `--burst` requests (default three times the queue and the processes) sent at once, each
   on a connection of its own: those the queue cannot take get 503 with Retry-After at once.

Every request is counted once: sent = answered (a status) + failed (no answer: lost).

    python benchmarks/bench_service.py --requests 1000 --clients 8
"""

from __future__ import annotations

import argparse
import concurrent.futures
import http.client
import itertools
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import vlcpose
from vlcpose.cli import main
from vlcpose.io import load_camera, read_photo
from vlcpose.sim.photo import luxapose_rig

REQUEST_TIMEOUT_S = 120.0


def render(folder: Path, photos: int, seed: int) -> tuple[Path, Path, list[Path]]:
    """The rig's site file, the photos' camera file and the photos."""
    rig, phone = luxapose_rig()
    (folder / "rig.json").write_text(json.dumps(rig.to_dict()))
    crop = {
        "fx": 5620.0,
        "fy": 5620.0,
        "cx": 799.5,
        "cy": 799.5,
        "width": 1600,
        "height": 1600,
        "row_time": phone.row_time,
    }
    (folder / "crop.json").write_text(json.dumps(crop))
    argv = [
        "render",
        "--beacons",
        str(folder / "rig.json"),
        "--camera",
        str(folder / "crop.json"),
        "--out",
        str(folder / "shots"),
        "--photos",
        str(photos),
        "--distance",
        "2.5",
        "3.5",
        "--tilt",
        "8",
        "--margin",
        "40",
        "--seed",
        str(seed),
    ]
    if main(argv) != 0:
        raise SystemExit("rendering failed")
    return folder / "rig.json", folder / "shots.camera.json", sorted((folder / "shots").glob("*.jpg"))


def expected_answers(site_file: Path, camera_file: Path, photos: list[Path]) -> list[dict]:
    """The library's answer for each photo."""
    site, camera = vlcpose.Site.load(site_file), load_camera(camera_file)
    return [
        json.loads(json.dumps(vlcpose.locate_image(read_photo(photo)[0], camera, site).as_dict(site)))
        for photo in photos
    ]


_PEER = {}


def _peer_start(site_file: str, camera_file: str, first_photo: str) -> None:
    _PEER["site"], _PEER["camera"] = vlcpose.Site.load(site_file), load_camera(camera_file)
    _peer_photo(first_photo)  # the first photo loads code the later ones reuse: not timed


def _peer_photo(photo: str) -> float:
    """CPU seconds of one photo located by the library (read, then locate_image)."""
    started = time.process_time()
    vlcpose.locate_image(read_photo(photo)[0], _PEER["camera"], _PEER["site"])
    return time.process_time() - started


def library_rate(
    site_file: Path, camera_file: Path, photos: list[Path], processes: int, count: int
) -> tuple[float, float]:
    """(photos per second, median CPU seconds a photo) of the library in `processes` processes
    side by side, `count` photos in all."""
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(
        processes,
        mp_context=context,
        initializer=_peer_start,
        initargs=(str(site_file), str(camera_file), str(photos[0])),
    ) as pool:
        list(pool.map(_peer_photo, [str(photos[0])] * processes))  # every process started and warm
        started = time.perf_counter()
        cpu = list(pool.map(_peer_photo, [str(photos[k % len(photos)]) for k in range(count)]))
        wall = time.perf_counter() - started
    return count / wall, float(np.median(cpu))


def cpu_seconds(pids) -> float:
    """User and system CPU seconds of these processes so far (/proc/PID/stat)."""
    total = 0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK")


def right(answer, expected: dict) -> bool:
    return isinstance(answer, dict) and all(
        answer.get(k) == expected[k] for k in ("status", "position", "rotation", "covariance")
    )


class Server:
    def __init__(self, site_file, camera_file, workers: int, queue: int, folder: Path):
        self.out = folder / "serve.out"
        with open(self.out, "w") as out:
            self.process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "vlcpose.cli",
                    "serve",
                    "--site",
                    str(site_file),
                    "--camera",
                    str(camera_file),
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--workers",
                    str(workers),
                    "--queue",
                    str(queue),
                    "--quiet",
                ],
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            lines = [line for line in self.out.read_text().splitlines() if line.startswith("vlcpose serve: http")]
            if lines:
                self.host, port = lines[0].split()[2].split("//")[1].rstrip("/").rsplit(":", 1)
                self.port = int(port)
                return
            if self.process.poll() is not None:
                raise SystemExit(f"vlcpose serve exited: {self.out.read_text()}")
            time.sleep(0.1)
        self.process.kill()
        raise SystemExit("vlcpose serve did not start")

    def connection(self) -> http.client.HTTPConnection:
        return http.client.HTTPConnection(self.host, self.port, timeout=REQUEST_TIMEOUT_S)

    def stop(self) -> None:
        self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(60)
        except subprocess.TimeoutExpired:
            self.process.kill()


def locate(connection, photo: bytes, device: str):
    """(status, answer or reason, Retry-After or None, latency s); status None where the request
    got no answer at all (the connection failed): a lost request."""
    started = time.perf_counter()
    try:
        connection.request("POST", f"/v1/locate?device={device}", body=photo, headers={"Content-Type": "image/jpeg"})
        response = connection.getresponse()
        answer = json.loads(response.read())
        return response.status, answer, response.getheader("Retry-After"), time.perf_counter() - started
    except (OSError, http.client.HTTPException, ValueError) as exc:
        connection.close()
        return None, f"{type(exc).__name__}: {exc}", None, time.perf_counter() - started


def load(
    server: Server, photos: list[bytes], expected: list[dict], requests: int, clients: int, max_seconds: float
) -> tuple[list, float]:
    """Each result: (photo index, status, right?, latency s)."""
    numbers = itertools.count()
    lock = threading.Lock()
    results: list = []
    deadline = time.monotonic() + max_seconds

    def client(name: str):
        connection = server.connection()
        while time.monotonic() < deadline:
            with lock:
                k = next(numbers)
            if k >= requests:
                break
            status, answer, _, latency = locate(connection, photos[k % len(photos)], name)
            with lock:
                results.append((k, status, status == 200 and right(answer, expected[k % len(photos)]), latency))
        connection.close()

    started = time.perf_counter()
    threads = [threading.Thread(target=client, args=(f"bench-{c}",)) for c in range(clients)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return results, time.perf_counter() - started


def burst(server: Server, photos: list[bytes], expected: list[dict], count: int) -> list:
    """Each result: (status, right?, Retry-After, latency s)."""
    barrier = threading.Barrier(count)
    results: list = [None] * count

    def one(k: int):
        connection = server.connection()
        connection.connect()
        barrier.wait()
        status, answer, retry_after, latency = locate(connection, photos[k % len(photos)], "burst")
        results[k] = (status, status == 200 and right(answer, expected[k % len(photos)]), retry_after, latency)
        connection.close()

    threads = [threading.Thread(target=one, args=(k,)) for k in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return results


def percentiles(latencies) -> str:
    if not latencies:
        return "none"
    p50, p95, p99 = np.percentile(latencies, [50, 95, 99])
    return f"p50 {1000 * p50:.0f} ms, p95 {1000 * p95:.0f} ms, p99 {1000 * p99:.0f} ms"


def counts(statuses) -> str:
    kinds = sorted({s for s in statuses}, key=lambda s: (s is None, s or 0))
    return ", ".join(f"{'no answer' if s is None else s}: {list(statuses).count(s)}" for s in kinds)


def run(args) -> int:
    workers = args.workers or len(os.sched_getaffinity(0))
    burst_size = args.burst or 3 * (args.queue + workers)
    if args.clients > args.queue + workers:
        raise SystemExit(
            f"--clients {args.clients} is more than the queue ({args.queue}) and the processes"
            f" ({workers}) hold: the load would be refused in part (503), which is the burst's test"
        )
    with tempfile.TemporaryDirectory(prefix="bench-service-") as folder:
        folder = Path(folder)
        site_file, camera_file, photo_files = render(folder, args.photos, args.seed)
        expected = expected_answers(site_file, camera_file, photo_files)
        peer_before = library_rate(site_file, camera_file, photo_files, workers, args.peer)
        photos = [p.read_bytes() for p in photo_files]
        server = Server(site_file, camera_file, workers, args.queue, folder)
        try:
            # Each solver process's first photo loads code the later ones reuse: not timed.
            warm = server.connection()
            for k in range(2 * workers):
                locate(warm, photos[k % len(photos)], "warm-up")
            warm.close()
            pids = [server.process.pid] + json.loads(_get(server, "/healthz"))["pids"]
            cpu_before = cpu_seconds(pids)
            results, wall = load(server, photos, expected, args.requests, args.clients, args.max_seconds)
            cpu = cpu_seconds(pids) - cpu_before
            bursts = burst(server, photos, expected, burst_size)
            health = json.loads(_get(server, "/healthz"))
        finally:
            server.stop()
        peer_after = library_rate(site_file, camera_file, photo_files, workers, args.peer)
    statuses = [r[1] for r in results]
    answered = [r for r in results if r[1] is not None]
    wrong = sum(1 for r in results if r[1] == 200 and not r[2])
    unsent = args.requests - len(results)
    rate = len(answered) / wall
    peer = (peer_before[0] + peer_after[0]) / 2
    peer_cpu = (peer_before[1] + peer_after[1]) / 2
    print(
        f"vlcpose serve on 127.0.0.1: {workers} solver processes, queue {args.queue}; {len(photos)} photos of the"
        f" Luxapose rig, 1600 x 1600 px (seed {args.seed}); load average {os.getloadavg()[0]:.1f} at the end"
    )
    print(
        f"library alone, {workers} processes side by side, {args.peer} photos: {peer_before[0]:.2f} photos/s before"
        f" the load, {peer_after[0]:.2f} after; {1000 * peer_cpu:.0f} ms of CPU a photo (median)"
    )
    print(
        f"load: {len(results)} requests from {args.clients} clients in {wall:.1f} s: {rate:.2f} requests/s"
        f" ({100 * rate / peer:.0f} % of the library's), latency {percentiles([r[3] for r in answered])};"
        f" {1000 * cpu / max(len(answered), 1):.0f} ms of CPU a request in the service's processes"
        f" ({100 * cpu / max(len(answered), 1) / peer_cpu:.0f} % of the library's)"
    )
    print(
        f"load statuses: {counts(statuses)}; wrong answers {wrong}; lost {statuses.count(None)}"
        f"{f'; not sent within --max-seconds {unsent}' if unsent else ''}"
    )
    burst_statuses = [r[0] for r in bursts]
    refused = [r for r in bursts if r[0] == 503]
    print(
        f"burst: {burst_size} requests at once (queue {args.queue} + {workers} processes): {counts(burst_statuses)};"
        f" 503 latency {percentiles([r[3] for r in refused])}, 200 latency"
        f" {percentiles([r[3] for r in bursts if r[0] == 200])}"
    )
    missing_retry = sum(1 for r in refused if not (r[2] or "").isdigit())
    burst_wrong = sum(1 for r in bursts if r[0] == 200 and not r[1])
    lost = statuses.count(None) + burst_statuses.count(None)
    print(
        f"burst: wrong answers {burst_wrong}; 503 without Retry-After {missing_retry}; lost"
        f" {burst_statuses.count(None)}; solver processes replaced {health['replaced']}"
    )
    failed = (
        wrong
        or burst_wrong
        or lost
        or missing_retry
        or unsent
        or set(statuses) - {200}
        or set(burst_statuses) - {200, 503}
        or not refused
    )
    print("PASS: every request answered, none wrong" if not failed else "FAIL")
    return 1 if failed else 0


def _get(server: Server, path: str) -> bytes:
    connection = server.connection()
    try:
        connection.request("GET", path)
        return connection.getresponse().read()
    finally:
        connection.close()


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--requests", type=int, default=1000)
    p.add_argument("--clients", type=int, default=8)
    p.add_argument("--photos", type=int, default=20, help="distinct photos, rendered (default 20)")
    p.add_argument("--workers", type=int, default=0, help="solver processes (default one per core)")
    p.add_argument("--queue", type=int, default=16)
    p.add_argument("--burst", type=int, default=0, help="requests at once (default 3 x (queue + workers))")
    p.add_argument("--max-seconds", type=float, default=900.0, help="the load's time limit (default 900)")
    p.add_argument(
        "--peer",
        type=int,
        default=100,
        help="photos the library locates as the peer, before and after the load (default 100)",
    )
    p.add_argument("--seed", type=int, default=0)
    return p


if __name__ == "__main__":
    sys.exit(run(parser().parse_args()))
