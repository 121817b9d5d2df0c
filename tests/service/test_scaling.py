"""More than one process: services that share one --db (several behind a load balancer, or
uvicorn's --workers) show every device and feed every pose, a restart keeps them; and a service
writes nothing outside its temporary folder. Slow tier: each test starts two to four services."""

from __future__ import annotations

import http.client
import json
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import vlcpose
from vlcpose.io import load_camera, read_photo

from .conftest import environment, multipart
from .test_api import _read_event

pytestmark = pytest.mark.slow


def post(service, photo, device):
    status, _, answer = service.request(
        "POST", f"/v1/locate?device={device}", photo.read_bytes(), {"Content-Type": "image/jpeg"}
    )
    assert status == 200, answer
    return answer


def listed(service) -> dict:
    return {entry["device"]: entry for entry in service.request("GET", "/v1/devices")[2]["devices"]}


def test_services_sharing_a_db_show_and_feed_each_others_poses_and_a_restart_keeps_them(serve, lab, tmp_path):
    db = tmp_path / "devices.db"
    first = serve("--site", lab["site"], "--camera", lab["camera"], "--db", db, "--workers", 2, wait=False)
    second = serve(
        "--site", lab["site"], "--camera", lab["camera"], "--db", db, "--workers", 1, "--calibration-px", 1.5
    ).wait()
    first.wait()
    health = first.health()
    assert health["workers"] == health["ready"] == 2 and len(set(health["pids"])) == 2
    assert health["store"] == "sqlite" and second.health()["workers"] == 1

    feed = http.client.HTTPConnection(second.host, second.port, timeout=30)
    feed.request("GET", "/v1/feed")
    stream = feed.getresponse()
    try:
        from_first = post(first, lab["photos"][0], "shared-a")
        event = _read_event(stream)
    finally:
        feed.close()
    assert event["id"] == from_first["id"] and event["position"] == from_first["position"]
    from_second = post(second, lab["photos"][1], "shared-b")
    for service in (first, second):
        devices = listed(service)
        assert devices["shared-a"]["position"] == from_first["position"]
        assert devices["shared-b"]["position"] == from_second["position"]
    # --calibration-px reached the second's solver processes only.
    assert from_first["calibration_px"] == 0.0 and from_second["calibration_px"] == 1.5
    image, _ = read_photo(lab["photos"][1])
    site = vlcpose.Site.load(lab["site"])
    expected = vlcpose.locate_image(image, load_camera(lab["camera"]), site, calibration_px=1.5).as_dict(site)
    assert from_second["covariance"] == expected["covariance"]

    before = listed(first)
    assert first.stop() == 0 and second.stop() == 0
    again = serve("--site", lab["site"], "--camera", lab["camera"], "--db", db, "--workers", 1)
    assert listed(again) == before
    assert post(again, lab["photos"][2], "shared-a")["id"] == from_second["id"] + 1


def test_the_service_writes_only_in_its_temporary_folder(serve, lab, tmp_path):
    folders = {name: tmp_path / name for name in ("cwd", "home", "tmp")}
    for folder in folders.values():
        folder.mkdir()
    env = environment(HOME=str(folders["home"]), TMPDIR=str(folders["tmp"]), XDG_CACHE_HOME="", MPLCONFIGDIR="")
    env = {k: v for k, v in env.items() if v != ""}
    service = serve("--site", lab["site"], "--camera", lab["camera"], "--workers", 1, env=env, cwd=folders["cwd"])
    during = sorted(p.name for p in folders["tmp"].iterdir())
    assert len(during) == 1 and during[0].startswith("vlcpose-serve-")
    # A form over a megabyte, which the form parser spools to a file, and a camera file.
    photo = lab["photos"][0].read_bytes()
    padded = photo + bytes(1_500_000)
    body, content_type = multipart(
        {
            "photo": ("big.jpg", padded),
            "device": "sandboxed",
            "camera": (
                "own.json",
                json.dumps(
                    {
                        "fx": 5620.0,
                        "fy": 5620.0,
                        "cx": 799.5,
                        "cy": 799.5,
                        "width": 1600,
                        "height": 1600,
                        "row_time": 1 / 47_540,
                    }
                ).encode(),
            ),
        }
    )
    status, _, answer = service.request("POST", "/v1/locate", body, {"Content-Type": content_type})
    assert status == 200 and answer["status"] == "ok", answer
    assert service.request("POST", "/v1/locate", photo, {"Content-Type": "image/jpeg"})[0] == 200
    request = {
        "points": [[100, 100], [900, 120], [880, 900], [120, 880]],
        "world_points": [[2, 2, 3.5], [3, 2, 3.5], [3, 3, 3.5], [2, 3, 3.5]],
    }
    assert service.request("POST", "/v1/solve", json.dumps(request), {"Content-Type": "application/json"})[0] == 200
    assert list((folders["tmp"] / during[0]).iterdir()) == []
    # Told to stop, it ends its open feeds rather than waiting for them, and cleans up.
    feed = http.client.HTTPConnection(service.host, service.port, timeout=30)
    feed.request("GET", "/v1/feed")
    stream = feed.getresponse()
    started = time.monotonic()
    assert service.stop() == 0
    assert stream.read().startswith(b"retry: ") and time.monotonic() - started < 10
    feed.close()
    assert "Traceback" not in service.err.read_text()
    for name, folder in folders.items():
        assert list(folder.rglob("*")) == [], name


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_uvicorns_workers_share_the_devices_through_the_db(lab, tmp_path):
    port = _free_port()
    env = environment(
        VLCPOSE_SITE=lab["site"],
        VLCPOSE_CAMERA=lab["camera"],
        VLCPOSE_DB=str(tmp_path / "d.db"),
        VLCPOSE_WORKERS="1",
        VLCPOSE_TOKEN="shared-token",
    )
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "--factory",
            "vlcpose.service.app:from_environment",
            "--workers",
            "2",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        from .conftest import Service

        client = Service.__new__(Service)
        client.host, client.port = "127.0.0.1", port
        deadline = time.monotonic() + 120
        while True:
            try:
                if client.request("GET", "/healthz")[0] == 200:
                    break
            except OSError:
                pass
            assert time.monotonic() < deadline and server.poll() is None, "uvicorn did not start"
            time.sleep(0.2)
        # Each request on a connection of its own, which either server process may take.
        positions = {}
        for k, photo in enumerate(lab["photos"]):
            status, _, answer = client.request(
                "POST",
                f"/v1/locate?device=w{k}",
                photo.read_bytes(),
                {"Content-Type": "image/jpeg"},
                token="shared-token",
            )
            assert status == 200
            positions[f"w{k}"] = answer["position"]
        for _ in range(12):
            status, _, answer = client.request("GET", "/v1/devices", token="shared-token")
            assert status == 200
            assert {d["device"]: d["position"] for d in answer["devices"]} == positions
        # Both server processes answer (each with its own solver process), whichever takes a request.
        pids = set()
        for _ in range(200):
            pids.update(client.request("GET", "/healthz")[2]["pids"])
            if len(pids) == 2:
                break
        assert len(pids) == 2, pids
        assert client.request("GET", "/v1/devices")[0] == 401
    finally:
        server.terminate()
        output, _ = server.communicate(timeout=60)
    assert "Started parent process" in output
    assert np.isfinite(np.array(list(positions.values()))).all()
