"""What the service's tests share: a lab site and rendered photos of it (`vlcpose render
--beacons`), and `vlcpose serve` run as a user runs it, in a process of its own, on 127.0.0.x."""

from __future__ import annotations

import http.client
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from vlcpose.cli import main
from vlcpose.sim.photo import luxapose_rig

# The rig's beacons under a 3.5 m ceiling, two luminaires beside them (the map draws both kinds).
CEILING_M = 3.5
LUMINAIRES = [
    {"id": 7, "vertices": [[1.2, 1.5, 3.5], [1.2, 2.1, 3.5], [1.8, 2.1, 3.5], [1.8, 1.5, 3.5]]},
    {"id": 8, "vertices": [[3.3, 2.9, 3.5], [3.3, 3.5, 3.5], [3.9, 3.5, 3.5], [3.9, 2.9, 3.5]], "kind": "leds"},
]
ROOM = (0.5, 0.5, 0.0, 4.5, 4.5, 3.6)
PHOTOS = 6
START_TIMEOUT_S = 120.0


@pytest.fixture(scope="session")
def lab(tmp_path_factory) -> dict:
    """{"site", "camera", "photos": [paths], "truth": [poses], "crop_camera"}: the lab's site
    file, six photos rendered by `vlcpose render --beacons` on a 1600 x 1600 crop of the Luxapose
    phone's sensor (its focal length and row time), 2.6-3.2 m below the beacons, their camera file
    and their truth."""
    folder = tmp_path_factory.mktemp("lab")
    rig, phone = luxapose_rig()
    site = rig.to_dict()
    for beacon in site["beacons"]:
        beacon["position"][2] = CEILING_M
    site["luminaires"] = LUMINAIRES
    (folder / "lab.json").write_text(json.dumps(site))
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
    assert (
        main(
            [
                "render",
                "--beacons",
                str(folder / "lab.json"),
                "--camera",
                str(folder / "crop.json"),
                "--out",
                str(folder / "shots"),
                "--photos",
                str(PHOTOS),
                "--distance",
                "2.6",
                "3.2",
                "--tilt",
                "10",
                "--margin",
                "40",
                "--seed",
                "3",
            ]
        )
        == 0
    )
    truth = json.loads((folder / "shots.truth.json").read_text())["photos"]
    return {
        "folder": folder,
        "site": str(folder / "lab.json"),
        "camera": str(folder / "shots.camera.json"),
        "photos": sorted((folder / "shots").glob("*.jpg")),
        "truth": truth,
        "site_dict": site,
    }


class Service:
    """`vlcpose serve ARGS` in its own process; `request` talks to it, `stop` ends it (SIGINT, as
    Ctrl-C does)."""

    def __init__(self, args, folder: Path, env=None, cwd=None, wait=True):
        self.folder = folder
        stem = folder / f"serve-{uuid.uuid4().hex[:8]}"
        self.out, self.err = stem.with_suffix(".out"), stem.with_suffix(".err")
        with open(self.out, "w") as out, open(self.err, "w") as err:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "vlcpose.cli", "serve", "--port", "0", *args],
                stdout=out,
                stderr=err,
                env=env,
                cwd=cwd,
            )
        if wait:
            self.wait()

    def wait(self) -> Service:
        """Returns once the service says where it listens (its solver processes ready)."""
        self.url = self._wait_for_url()
        host_port = self.url.split("//")[1].rstrip("/")
        self.host, port = host_port.rsplit(":", 1)
        self.port = int(port)
        return self

    def _wait_for_url(self) -> str:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            for line in self.out.read_text().splitlines():
                if line.startswith("vlcpose serve: http://"):
                    return line.split()[2]
            if self.process.poll() is not None:
                raise AssertionError(f"vlcpose serve exited {self.process.returncode}: {self.err.read_text()}")
            time.sleep(0.1)
        self.process.kill()
        raise AssertionError(f"vlcpose serve did not start in {START_TIMEOUT_S} s: {self.err.read_text()}")

    def request(self, method: str, path: str, body=None, headers=None, token=None, timeout=60.0):
        """(status, headers (lower-case names), the answer: JSON decoded, else bytes)."""
        headers = dict(headers or {})
        if token is not None:
            headers["Authorization"] = f"Bearer {token}"
        connection = http.client.HTTPConnection(self.host, self.port, timeout=timeout)
        try:
            connection.request(method, path, body=body, headers=headers)
            response = connection.getresponse()
            content = response.read()
            names = {k.lower(): v for k, v in response.getheaders()}
        finally:
            connection.close()
        if names.get("content-type", "").startswith("application/json"):
            content = json.loads(content)
        return response.status, names, content

    def health(self) -> dict:
        return self.request("GET", "/healthz")[2]

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode


@pytest.fixture
def serve(tmp_path):
    """Starts services (`serve(args...)`) that are stopped after the test."""
    started = []

    def start(*args, env=None, cwd=None, wait=True) -> Service:
        service = Service([str(a) for a in args], tmp_path, env=env, cwd=cwd, wait=wait)
        started.append(service)
        return service

    yield start
    for service in started:
        service.stop()


def multipart(fields: dict) -> tuple[bytes, str]:
    """A multipart/form-data body of {name: str or (file name, bytes)}, and its Content-Type."""
    boundary = uuid.uuid4().hex
    parts = []
    for name, value in fields.items():
        if isinstance(value, tuple):
            filename, content = value
            head = (
                f'Content-Disposition: form-data; name="{name}"; filename="{filename}"\r\n'
                "Content-Type: application/octet-stream\r\n\r\n"
            )
        else:
            head, content = f'Content-Disposition: form-data; name="{name}"\r\n\r\n', value.encode()
        parts.append(f"--{boundary}\r\n".encode() + head.encode() + content + b"\r\n")
    return b"".join(parts) + f"--{boundary}--\r\n".encode(), f"multipart/form-data; boundary={boundary}"


def listening_address(port: int) -> str:
    """The IPv4 address a socket of this machine listens on at `port` (/proc/net/tcp)."""
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        address, local_port = fields[1].split(":")
        if int(local_port, 16) == port and fields[3] == "0A":
            return ".".join(str(int(address[i : i + 2], 16)) for i in (6, 4, 2, 0))
    raise AssertionError(f"nothing listens on port {port}")


def environment(**changes) -> dict:
    return {**os.environ, **changes}
