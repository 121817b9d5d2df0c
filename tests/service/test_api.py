"""The service's API as a client sees it: every endpoint, the token, and every refusal of bad
input, each with a one-line reason (`vlcpose serve`, one solver process, behind a token)."""

from __future__ import annotations

import dataclasses
import http.client
import json

import cv2
import numpy as np
import pytest

import vlcpose
from vlcpose.cli import main
from vlcpose.io import load_camera, read_photo

from .conftest import ROOM, Service, listening_address, multipart

TOKEN = "lab-secret-7"


@pytest.fixture(scope="module")
def service(lab, tmp_path_factory):
    running = Service(
        [
            "--site",
            lab["site"],
            "--camera",
            lab["camera"],
            "--token",
            TOKEN,
            "--workers",
            "1",
            "--bounds",
            *map(str, ROOM),
        ],
        tmp_path_factory.mktemp("service"),
    )
    yield running
    running.stop()


def call(service, method, path, body=None, headers=None, token=TOKEN):
    return service.request(method, path, body=body, headers=headers, token=token)


def post_photo(service, photo, device=None, token=TOKEN):
    path = "/v1/locate" + (f"?device={device}" if device else "")
    return call(service, "POST", path, photo.read_bytes(), {"Content-Type": "image/jpeg"}, token=token)


def one_line_refusal(answer) -> str:
    detail = answer["detail"]
    assert isinstance(detail, str) and detail and "\n" not in detail, answer
    return detail


def test_health_page_and_schema_are_open_and_describe_the_api(service):
    status, _, health = service.request("GET", "/healthz")
    assert status == 200 and health["status"] == "ok" and health["workers"] == health["ready"] == 1
    status, headers, page = service.request("GET", "/")
    assert status == 200 and headers["content-type"].startswith("text/html") and b"/static/map.js" in page
    status, headers, script = service.request("GET", "/static/map.js")
    assert status == 200 and b"/v1/feed" in script and b"/v1/locate" in script
    status, _, schema = service.request("GET", "/openapi.json")
    assert status == 200
    paths = schema["paths"]
    assert {"/v1/locate", "/v1/solve", "/v1/site", "/v1/devices", "/v1/feed", "/healthz"} <= set(paths)
    body = paths["/v1/locate"]["post"]["requestBody"]["content"]
    assert {"image/jpeg", "image/png", "multipart/form-data"} <= set(body)
    assert {"photo", "device", "camera"} <= set(body["multipart/form-data"]["schema"]["properties"])
    solve = schema["components"]["schemas"]["SolveRequest"]["properties"]
    assert {
        "points",
        "world_points",
        "camera",
        "sigma_px",
        "gravity",
        "gravity_sigma",
        "bounds",
        "world_sigma_m",
        "max_reprojection",
    } == set(solve)
    assert {"401", "413", "422", "503"} <= set(paths["/v1/locate"]["post"]["responses"])


@pytest.mark.parametrize(
    "method, path",
    [("GET", "/v1/site"), ("GET", "/v1/devices"), ("GET", "/v1/feed"), ("POST", "/v1/locate"), ("POST", "/v1/solve")],
)
def test_the_api_refuses_a_request_without_the_token(service, method, path):
    for token, words in ((None, "no bearer token"), ("not-it", "wrong bearer token")):
        status, headers, answer = service.request(method, path, body=b"{}" if method == "POST" else None, token=token)
        assert status == 401 and headers["www-authenticate"] == "Bearer"
        assert one_line_refusal(answer).startswith(words)


def test_it_listens_on_the_loopback_address_unless_told_otherwise(service):
    assert service.host == "127.0.0.1"
    assert listening_address(service.port) == "127.0.0.1"


def test_site_answers_the_site_file_the_room_and_the_camera(service, lab):
    status, _, answer = call(service, "GET", "/v1/site")
    assert status == 200
    assert answer["site"] == json.loads(json.dumps(vlcpose.Site.load(lab["site"]).to_dict()))
    assert answer["bounds"] == {"min": list(ROOM[:3]), "max": list(ROOM[3:]), "given": True}
    assert answer["camera"] == json.loads(json.dumps(dataclasses.asdict(load_camera(lab["camera"]))))


def test_locate_answers_the_pose_json_of_the_command_line_plus_timings(service, lab, tmp_path):
    photo = lab["photos"][0]
    status, _, answer = post_photo(service, photo, device="robot-pose-json")
    assert status == 200
    out = tmp_path / "pose.json"
    assert main(["locate", str(photo), "--camera", lab["camera"], "--site", lab["site"], "--out", str(out)]) == 0
    expected = json.loads(out.read_text())
    assert {k: v for k, v in answer.items() if k in expected} == expected
    assert answer["status"] == "ok" and answer["device"] == "robot-pose-json" and answer["id"] >= 1
    assert answer["camera"] == {"width": 1600, "height": 1600, "turns": 0}
    timings = answer["timings"]
    assert set(timings) == {"receive_s", "queue_s", "read_s", "locate_s", "total_s"}
    assert 0 < timings["locate_s"] < timings["total_s"]
    truth = np.array(lab["truth"][0]["position"])
    sd = np.sqrt(np.diag(np.array(answer["covariance"]))[3:])
    assert (np.abs(np.array(answer["position"]) - truth) < 4 * sd).all()


def test_locate_takes_a_form_with_the_device_and_its_own_camera_file(service, lab, tmp_path):
    photo = lab["photos"][1]
    camera = dataclasses.replace(load_camera(lab["camera"]), calibration_px=2.0)
    text = "\n".join(f"{k}: {v}" for k, v in dataclasses.asdict(camera).items() if v is not None)
    body, content_type = multipart(
        {
            "photo": (photo.name, photo.read_bytes()),
            "device": "phone-own-camera",
            "camera": ("phone.yaml", text.encode()),
        }
    )
    status, _, answer = call(service, "POST", "/v1/locate", body, {"Content-Type": content_type})
    assert status == 200 and answer["device"] == "phone-own-camera"
    image, _ = read_photo(photo)
    site = vlcpose.Site.load(lab["site"])
    expected = json.loads(json.dumps(vlcpose.locate_image(image, camera, site).as_dict(site)))
    assert answer["calibration_px"] == 2.0
    assert {k: v for k, v in answer.items() if k in expected} == expected
    # Without it, the service's camera (calibration_px 0): a smaller covariance.
    _, _, own = post_photo(service, photo)
    assert np.trace(np.array(own["covariance"])) < np.trace(np.array(answer["covariance"]))


def test_a_landscape_camera_file_takes_a_portrait_photo(service, lab, tmp_path):
    landscape = {
        "fx": 4500.0,
        "fy": 4500.0,
        "cx": 799.5,
        "cy": 599.5,
        "width": 1600,
        "height": 1200,
        "row_time": 1 / 47_540,
    }
    (tmp_path / "landscape.json").write_text(json.dumps(landscape))
    assert (
        main(
            [
                "render",
                "--beacons",
                lab["site"],
                "--camera",
                str(tmp_path / "landscape.json"),
                "--portrait",
                "--out",
                str(tmp_path / "portrait.jpg"),
                "--distance",
                "3.0",
                "3.2",
                "--tilt",
                "5",
                "--margin",
                "30",
                "--seed",
                "8",
            ]
        )
        == 0
    )
    photo = (tmp_path / "portrait.jpg").read_bytes()
    assert cv2.imdecode(np.frombuffer(photo, np.uint8), cv2.IMREAD_GRAYSCALE).shape == (1600, 1200)
    body, content_type = multipart(
        {"photo": ("portrait.jpg", photo), "camera": ("landscape.json", json.dumps(landscape).encode())}
    )
    status, _, answer = call(service, "POST", "/v1/locate", body, {"Content-Type": content_type})
    assert status == 200 and answer["status"] == "ok", answer
    assert answer["camera"] == {"width": 1200, "height": 1600, "turns": 0}
    truth = json.loads((tmp_path / "portrait.jpg.truth.json").read_text())["photos"][0]["position"]
    assert np.linalg.norm(np.array(answer["position"]) - truth) < 0.02


def test_devices_hold_each_devices_last_pose_and_trail_and_not_the_anonymous(service, lab):
    answers = {}
    for k, photo in enumerate(lab["photos"][:5]):
        device = "trail-a" if k % 2 == 0 else "trail-b"
        status, _, answer = post_photo(service, photo, device=device)
        assert status == 200
        answers.setdefault(device, []).append(answer)
    _, _, anonymous = post_photo(service, lab["photos"][5])
    assert anonymous["device"] is None and anonymous["id"] > answers["trail-b"][-1]["id"]
    status, _, listed = call(service, "GET", "/v1/devices")
    assert status == 200 and listed["last_id"] >= anonymous["id"]
    entries = {entry["device"]: entry for entry in listed["devices"]}
    assert None not in entries
    for device, posted in answers.items():
        entry = entries[device]
        assert entry["id"] == posted[-1]["id"] and entry["position"] == posted[-1]["position"]
        assert entry["covariance"] == posted[-1]["covariance"] and entry["status"] == "ok"
        assert entry["trail"] == [answer["position"] for answer in posted]


def _read_event(response) -> dict:
    """The next `event: pose` of a server-sent event stream."""
    fields = {}
    while True:
        line = response.fp.readline().decode().rstrip("\n")
        if line == "":
            if fields.get("event") == "pose":
                return {"id": int(fields["id"]), **json.loads(fields["data"])}
            fields = {}
        elif not line.startswith(":"):
            name, _, value = line.partition(":")
            fields[name] = value.strip()


def _open_feed(service, path="/v1/feed"):
    connection = http.client.HTTPConnection(service.host, service.port, timeout=30)
    connection.request("GET", path, headers={"Authorization": f"Bearer {TOKEN}"})
    response = connection.getresponse()
    assert response.status == 200 and response.getheader("content-type").startswith("text/event-stream")
    return connection, response


def test_the_feed_streams_each_new_pose_and_replays_after_an_id(service, lab):
    connection, response = _open_feed(service)
    try:
        _, _, answer = post_photo(service, lab["photos"][2], device="feed-1")
        event = _read_event(response)
        while event["device"] != "feed-1":
            event = _read_event(response)
    finally:
        connection.close()
    assert event["id"] == answer["id"] and event["position"] == answer["position"]
    assert event["rotation"] == answer["rotation"] and event["covariance"] == answer["covariance"]
    assert event["status"] == answer["status"] and event["reason"] == answer["reason"] and event["time"] > 0
    connection, response = _open_feed(service, f"/v1/feed?after={answer['id'] - 1}")
    try:
        assert _read_event(response)["id"] == answer["id"]
    finally:
        connection.close()


def _scene(camera, count=5, seed=4):
    """`count` world points 2.6-3.4 m above a camera looking up, and their pixels."""
    rng = np.random.default_rng(seed)
    world = np.column_stack((rng.uniform(2.2, 2.8, count), rng.uniform(2.2, 2.8, count), rng.uniform(3.3, 3.5, count)))
    rotation = vlcpose.model.rotation.from_rotvec(np.array([0.03, -0.02, 0.4]))
    position = np.array([2.45, 2.55, 0.5])
    pixels = camera.project((world - position) @ rotation)
    return world, pixels + rng.normal(0, 0.3, pixels.shape)


def _nan_as_none(value):
    return json.loads(json.dumps(np.asarray(value, dtype=float).tolist()).replace("NaN", "null"))


def test_solve_answers_the_pose_result_of_solve_points_with_gravity_and_bounds(service, lab):
    camera = load_camera(lab["camera"])
    world, pixels = _scene(camera)
    pixels[2] = np.nan
    gravity = np.array([0.0, 0.0, 1.0])
    bounds = ((0.0, 0.0, 0.0), (5.0, 5.0, 3.6))
    request = {
        "points": _nan_as_none(pixels),
        "world_points": world.tolist(),
        "sigma_px": 0.3,
        "gravity": gravity.tolist(),
        "gravity_sigma": 0.05,
        "bounds": [list(b) for b in bounds],
    }
    status, _, answer = call(service, "POST", "/v1/solve", json.dumps(request), {"Content-Type": "application/json"})
    assert status == 200, answer
    expected = vlcpose.solve_points(
        pixels, camera, world, sigma_px=0.3, gravity=gravity, gravity_sigma=0.05, bounds=bounds
    )
    assert answer["status"] == expected.status and answer["ok"] == bool(expected.ok) and answer["method"] == "ml"
    np.testing.assert_allclose(answer["position"], expected.pose.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(answer["rotation"], expected.pose.rotation, rtol=0, atol=1e-12)
    np.testing.assert_allclose(answer["covariance"], expected.covariance, rtol=1e-9, atol=0)
    np.testing.assert_allclose(answer["quaternion_xyzw"], expected.pose.quaternion(), rtol=0, atol=1e-12)
    assert answer["points"][2] == [None, None]
    assert answer["alternative"]["position"] == _nan_as_none(expected.alternative.position)
    # Without the prior, another pose: gravity= was not ignored.
    free = vlcpose.solve_points(pixels, camera, world, sigma_px=0.3)
    assert not np.allclose(free.pose.position, expected.pose.position, rtol=0, atol=1e-9)


def test_solve_takes_a_batch_and_a_camera_of_its_own(service, lab):
    camera = dataclasses.replace(load_camera(lab["camera"]), fx=5000.0, fy=5000.0)
    world, pixels = _scene(camera, count=4)
    batch = np.stack([pixels, pixels + 0.2, pixels[::-1]])
    fields = {k: v for k, v in dataclasses.asdict(camera).items() if v is not None}
    request = {
        "points": batch.tolist(),
        "world_points": world.tolist(),
        "camera": fields,
        "sigma_px": [0.3, 0.3, 0.4, 0.5],
    }
    status, _, answer = call(service, "POST", "/v1/solve", json.dumps(request), {"Content-Type": "application/json"})
    assert status == 200, answer
    expected = vlcpose.solve_points(batch, camera, world, sigma_px=np.array([0.3, 0.3, 0.4, 0.5]))
    assert answer["status"] == list(expected.status) and len(answer["position"]) == 3
    np.testing.assert_allclose(answer["position"], expected.pose.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(answer["reprojection_rms"], expected.reprojection_rms, rtol=1e-12)


def test_a_body_that_is_not_a_photo_is_refused_with_its_reason(service):
    status, _, answer = call(service, "POST", "/v1/locate", b"GIF89a not a photo", {"Content-Type": "image/gif"})
    assert status == 415 and "not a JPEG or PNG photo" in one_line_refusal(answer)
    status, _, answer = call(service, "POST", "/v1/locate", b"", {"Content-Type": "image/jpeg"})
    assert status == 422 and "empty" in one_line_refusal(answer)
    body, content_type = multipart({"device": "no-photo"})
    status, _, answer = call(service, "POST", "/v1/locate", body, {"Content-Type": content_type})
    assert status == 422 and 'file part named "photo"' in one_line_refusal(answer)
    truncated = b"\xff\xd8\xff\xe0" + bytes(100)
    status, _, answer = call(service, "POST", "/v1/locate", truncated, {"Content-Type": "image/jpeg"})
    assert status == 422 and one_line_refusal(answer) == "image 'the body' cannot be read"


def test_a_photo_of_the_wrong_size_for_the_camera_is_refused(service):
    ok, png = cv2.imencode(".png", np.zeros((600, 800), np.uint8))
    status, _, answer = call(service, "POST", "/v1/locate", png.tobytes(), {"Content-Type": "image/png"})
    assert status == 422
    assert one_line_refusal(answer).startswith("the image is 800 x 600 px, the camera 1600 x 1600 px")


def test_a_bad_camera_file_or_device_id_is_refused(service, lab):
    photo = lab["photos"][0].read_bytes()
    body, content_type = multipart({"photo": ("p.jpg", photo), "camera": ("phone.json", b'{"fx": 100}')})
    status, _, answer = call(service, "POST", "/v1/locate", body, {"Content-Type": content_type})
    assert status == 422 and "phone.json" in one_line_refusal(answer) and "fy" in answer["detail"]
    status, _, answer = call(service, "POST", "/v1/locate?device=a%20b", photo, {"Content-Type": "image/jpeg"})
    assert status == 422 and one_line_refusal(answer).startswith("device 'a b' is not a device id")


@pytest.mark.parametrize(
    "body, code, words",
    [
        ('{"points": [[1, 2], ', 400, "malformed JSON: "),
        ('{"world_points": [[0, 0, 0]]}', 422, "body.points: Field required"),
        ('{"points": [[1, 2]], "world_points": [[0, 0, 3]], "sigma": 1}', 422, "body.sigma: Extra inputs"),
        (
            '{"points": [[1, 2, 3], [1, 2, 3], [4, 5, 6]], "world_points": [[0, 0, 3], [1, 0, 3], [0, 1, 3]]}',
            422,
            "points must have shape",
        ),
        (
            '{"points": [[1, 2], [3, 4], [5, 6]], "world_points": [[0, 0, 3], [1, 0, 3], [0, 1, 3]], "sigma_px": -1}',
            422,
            "sigma_px",
        ),
    ],
)
def test_bad_json_is_refused_with_its_reason(service, body, code, words):
    status, _, answer = call(service, "POST", "/v1/solve", body, {"Content-Type": "application/json"})
    assert status == code and words in one_line_refusal(answer), answer


def test_a_body_that_is_not_json_is_refused(service):
    status, _, answer = call(service, "POST", "/v1/solve", b"points=1", {"Content-Type": "text/plain"})
    assert status == 415 and "must be JSON" in one_line_refusal(answer)


def test_a_body_over_50_mb_is_refused_before_it_is_read(service):
    # The headers alone: the answer comes without the body's being sent.
    connection = http.client.HTTPConnection(service.host, service.port, timeout=30)
    try:
        connection.putrequest("POST", "/v1/locate")
        for name, value in (
            ("Authorization", f"Bearer {TOKEN}"),
            ("Content-Type", "image/jpeg"),
            ("Content-Length", "50000001"),
        ):
            connection.putheader(name, value)
        connection.endheaders()
        response = connection.getresponse()
        answer = json.loads(response.read())
    finally:
        connection.close()
    assert response.status == 413
    assert one_line_refusal(answer) == (
        "the body is larger than the service's limit of 50 MB (vlcpose serve --max-body-mb)"
    )
    # 50 MB itself is within the limit: on to the next check.
    status, _, answer = call(service, "POST", "/v1/locate", bytes(50_000_000), {"Content-Type": "image/jpeg"})
    assert status == 415, answer


def test_each_request_is_logged(service, lab):
    post_photo(service, lab["photos"][0])
    assert '"POST /v1/locate HTTP/1.1" 200' in service.out.read_text()
