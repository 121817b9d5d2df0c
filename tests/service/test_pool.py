"""The service under pressure: a full queue, a solver process that dies or hangs, a body over a
small limit, and the flags that set them (one solver process, a queue of one, a 4 s timeout,
0.1 MB bodies, on 127.0.0.2, quiet, with the map's error given on the command line)."""

from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import threading
import time

import pytest

import vlcpose
from vlcpose.io import load_camera, read_photo

from .conftest import Service, listening_address

TIMEOUT_S = 4.0
POSITION_SIGMA = 0.003


@pytest.fixture(scope="module")
def service(lab, tmp_path_factory):
    running = Service(
        [
            "--site",
            lab["site"],
            "--camera",
            lab["camera"],
            "--host",
            "127.0.0.2",
            "--workers",
            "1",
            "--queue",
            "1",
            "--timeout",
            str(TIMEOUT_S),
            "--max-body-mb",
            "0.1",
            "--position-sigma",
            str(POSITION_SIGMA),
            "--quiet",
        ],
        tmp_path_factory.mktemp("pool"),
    )
    yield running
    running.stop()


def post(service, photo: bytes, results: list | None = None):
    answer = service.request("POST", "/v1/locate", photo, {"Content-Type": "image/jpeg"})
    if results is not None:
        results.append(answer)
    return answer


def wait_for(condition, what: str, seconds: float = 60.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"not within {seconds} s: {what}")


def in_background(service, photo: bytes) -> tuple[threading.Thread, list]:
    results: list = []
    thread = threading.Thread(target=post, args=(service, photo, results))
    thread.start()
    return thread, results


def ready_pid(service) -> int:
    health = wait_for(lambda: (h := service.health())["ready"] == 1 and h["busy"] == 0 and h, "a ready process")
    return health["pids"][0]


def test_a_full_queue_answers_503_with_retry_after_at_once(service, lab):
    photo = lab["photos"][0].read_bytes()
    pid = ready_pid(service)
    os.kill(pid, signal.SIGSTOP)
    try:
        first, first_answer = in_background(service, photo)
        wait_for(lambda: service.health()["busy"] == 1, "the first request in the solver process")
        second, second_answer = in_background(service, photo)
        wait_for(lambda: service.health()["queued"] == 1, "the second request in the queue")
        started = time.monotonic()
        status, headers, answer = post(service, photo)
        elapsed = time.monotonic() - started
    finally:
        os.kill(pid, signal.SIGCONT)
    assert status == 503 and elapsed < 2.0
    assert int(headers["retry-after"]) >= 1
    assert answer["detail"].startswith("all 1 solver processes are busy and 1 requests wait for them: retry after")
    first.join(60)
    second.join(60)
    for status, _, located in (first_answer[0], second_answer[0]):
        assert status == 200 and located["status"] == "ok"


def test_a_request_whose_client_leaves_while_it_waits_leaves_the_queue_unsolved(service, lab):
    photo = lab["photos"][5].read_bytes()
    pid = ready_pid(service)
    dropped = service.health()["dropped"]
    os.kill(pid, signal.SIGSTOP)
    try:
        first, first_answer = in_background(service, photo)
        wait_for(lambda: service.health()["busy"] == 1, "the first request in the solver process")
        leaving = socket.create_connection((service.host, service.port), timeout=30)
        leaving.sendall(
            f"POST /v1/locate HTTP/1.1\r\nHost: x\r\nContent-Type: image/jpeg\r\nContent-Length:"
            f" {len(photo)}\r\n\r\n".encode()
            + photo
        )
        wait_for(lambda: service.health()["queued"] == 1, "the second request in the queue")
        leaving.close()
        health = wait_for(lambda: (h := service.health())["queued"] == 0 and h, "the left request out of the queue")
        assert health["dropped"] == dropped + 1
        # Its place is free at once: this one is queued, not refused.
        second, second_answer = in_background(service, photo)
        wait_for(lambda: service.health()["queued"] == 1, "the third request in the queue")
    finally:
        os.kill(pid, signal.SIGCONT)
    first.join(60)
    second.join(60)
    assert first_answer[0][0] == second_answer[0][0] == 200


def test_a_solver_process_that_dies_is_replaced_and_its_request_answered_500(service, lab):
    photo = lab["photos"][1].read_bytes()
    pid = ready_pid(service)
    replaced = service.health()["replaced"]
    os.kill(pid, signal.SIGSTOP)
    thread, results = in_background(service, photo)
    wait_for(lambda: service.health()["busy"] == 1, "the request in the solver process")
    os.kill(pid, signal.SIGKILL)
    thread.join(60)
    status, _, answer = results[0]
    assert status == 500
    assert answer["detail"].startswith(
        f"the solver process (pid {pid}) died while locating a photo (killed by signal SIGKILL); it is being replaced"
    )
    health = wait_for(lambda: (h := service.health())["ready"] == 1 and h, "a new solver process")
    assert health["pids"] != [pid] and health["replaced"] == replaced + 1
    status, _, answer = post(service, photo)
    assert status == 200 and answer["status"] == "ok"


@pytest.mark.slow
def test_a_request_past_the_timeout_answers_504_and_its_process_is_replaced(service, lab):
    photo = lab["photos"][2].read_bytes()
    pid = ready_pid(service)
    os.kill(pid, signal.SIGSTOP)
    started = time.monotonic()
    status, _, answer = post(service, photo)
    elapsed = time.monotonic() - started
    assert status == 504 and TIMEOUT_S <= elapsed < TIMEOUT_S + 3
    assert answer["detail"].startswith(
        f"locating a photo took longer than the service's timeout of 4 s: its solver process (pid {pid}) was stopped"
    )
    wait_for(lambda: service.health()["pids"] not in ([], [pid]), "a new solver process")
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert post(service, photo)[0] == 200


def _refused_body(service, headers: dict, body=None):
    """The answer to a POST /v1/locate of these headers and body (an iterable of chunks)."""
    connection = http.client.HTTPConnection(service.host, service.port, timeout=30)
    try:
        connection.putrequest("POST", "/v1/locate")
        for name, value in headers.items():
            connection.putheader(name, value)
        connection.endheaders()
        for chunk in body or ():
            connection.send(b"%x\r\n%s\r\n" % (len(chunk), chunk))
        if body is not None:
            connection.send(b"0\r\n\r\n")
        response = connection.getresponse()
        return response.status, json.loads(response.read())
    finally:
        connection.close()


def test_a_body_over_the_limit_is_refused_as_it_comes(service):
    # Told by its Content-Length: refused before a byte of it is sent.
    status, answer = _refused_body(service, {"Content-Type": "image/jpeg", "Content-Length": "100001"})
    assert status == 413 and answer["detail"] == (
        "the body is larger than the service's limit of 0.1 MB (vlcpose serve --max-body-mb)"
    )
    # Without one: counted as it comes, the byte past the limit refused.
    chunked = _refused_body(
        service, {"Content-Type": "image/jpeg", "Transfer-Encoding": "chunked"}, [bytes(10_000)] * 10 + [bytes(1)]
    )
    assert chunked == (413, answer)
    # At the limit, the next check.
    assert service.request("POST", "/v1/locate", bytes(100_000), {"Content-Type": "image/jpeg"})[0] == 415


def test_it_listens_where_told_and_nowhere_else(service):
    assert service.host == "127.0.0.2" and listening_address(service.port) == "127.0.0.2"
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", service.port), timeout=5).close()


def test_quiet_logs_no_request(service, lab):
    assert post(service, lab["photos"][3].read_bytes())[0] == 200
    assert "/v1/locate" not in service.out.read_text() + service.err.read_text()


def test_the_maps_error_given_on_the_command_line_weighs_the_pose(service, lab):
    photo = lab["photos"][4]
    status, _, answer = post(service, photo.read_bytes())
    assert status == 200
    image, _ = read_photo(photo)
    site, camera = vlcpose.Site.load(lab["site"]), load_camera(lab["camera"])
    expected = vlcpose.locate_image(image, camera, site.with_position_sigma(POSITION_SIGMA)).as_dict(site)
    assert answer["covariance"] == expected["covariance"] and answer["position"] == expected["position"]
    exact = vlcpose.locate_image(image, camera, site).as_dict(site)
    assert answer["covariance"] != exact["covariance"]
