"""The live map in a real browser: headless Chromium (Debian's, driven by Playwright) loads the
page of `vlcpose serve`, asks for the token, draws the site, takes a photo rendered by `vlcpose
render --beacons` (chosen and dropped), and draws each device where the API says it is, live
from the feed; a screenshot is kept as the test's artefact (results/artefacts/service_page.png,
or under VLCPOSE_ARTEFACTS)."""

from __future__ import annotations

import base64
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from .conftest import ROOM, Service

pytestmark = pytest.mark.slow

CHROMIUM = os.environ.get("VLCPOSE_CHROMIUM", "/usr/bin/chromium")
# Without the background-networking flags Chromium tries hosts this machine cannot reach.
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ARTEFACTS = Path(os.environ.get("VLCPOSE_ARTEFACTS", Path(__file__).resolve().parents[2] / "results" / "artefacts"))
TOKEN = "map-token"


def _unavailable(reason: str):
    if os.environ.get("VLCPOSE_REQUIRE_BROWSER"):
        pytest.fail(f"{reason} (VLCPOSE_REQUIRE_BROWSER is set: the browser test must run)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    if not os.access(CHROMIUM, os.X_OK):
        _unavailable(f"no Chromium at {CHROMIUM}: `sh tests/service/chromium.sh` installs Debian's (as root)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("Playwright is not installed (pip install 'vlcpose[browser]'; make test-all installs it)")
    with sync_playwright() as playwright, tempfile.TemporaryDirectory() as profile:
        context = playwright.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=FLAGS, viewport={"width": 1400, "height": 860}
        )
        yield context
        context.close()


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
            "2",
            "--bounds",
            *map(str, ROOM),
            "--quiet",
        ],
        tmp_path_factory.mktemp("page"),
    )
    yield running
    running.stop()


def post(service, photo, device):
    status, _, answer = service.request(
        "POST", f"/v1/locate?device={device}", photo.read_bytes(), {"Content-Type": "image/jpeg"}, token=TOKEN
    )
    assert status == 200 and answer["status"] == "ok", answer
    return answer


def centre(page, selector: str) -> np.ndarray:
    box = page.locator(selector).bounding_box()
    return np.array([box["x"] + box["width"] / 2, box["y"] + box["height"] / 2])


def world_of(page, lab, selector: str) -> tuple[np.ndarray, float]:
    """The world (x, y) where `selector` is drawn, read against two beacons drawn on the same map
    (their pixels and their known positions), and the metres one pixel spans."""
    beacons = np.array([b["position"][:2] for b in lab["site_dict"]["beacons"]])
    first = centre(page, '.beacon-group[data-index="0"] circle')
    last = centre(page, '.beacon-group[data-index="2"] circle')
    scale = (last - first) / (beacons[2] - beacons[0]) * [1, -1]  # px per m; the screen's y runs down
    assert abs(scale[0] - scale[1]) < 0.02 * scale[0]
    screen = centre(page, selector)
    return beacons[0] + (screen - first) / scale * [1, -1], 1.0 / scale.mean()


def assert_drawn_at(page, lab, device: str, answer: dict) -> None:
    marker = f'#map .device[data-device="{device}"] .marker'
    page.wait_for_selector(marker)
    page.wait_for_function(
        "([selector, id]) => document.querySelector(selector).dataset.id == id", arg=[marker, str(answer["id"])]
    )
    assert [float(page.get_attribute(marker, "data-x")), float(page.get_attribute(marker, "data-y"))] == answer[
        "position"
    ][:2]
    drawn, metres_per_px = world_of(page, lab, marker)
    assert np.abs(drawn - answer["position"][:2]).max() < metres_per_px, (drawn, answer["position"])
    covariance = np.array(answer["covariance"])[3:5, 3:5]
    major = float(page.get_attribute(f'#map .device[data-device="{device}"] .ellipse', "data-major-m"))
    assert major == pytest.approx(2 * np.sqrt(np.linalg.eigvalsh(covariance).max()), rel=1e-9)


def test_the_page_shows_the_site_and_every_located_camera_live(browser, service, lab):
    earlier = [post(service, photo, "robot-1") for photo in lab["photos"][:3]]
    page = browser.new_page()
    page.goto(service.url)
    page.wait_for_selector("#token-form:not([hidden])")
    page.fill("#token", TOKEN)
    page.click("#token-form button")
    page.wait_for_selector(".beacon-group")
    labels = page.locator(".beacon-label").all_text_contents()
    assert labels == [f"b{k} {int(b['frequency'])} Hz" for k, b in enumerate(lab["site_dict"]["beacons"])]
    assert page.locator(".luminaire-label").all_text_contents() == ["L7", "L8 (LEDs)"]
    assert page.text_content(".caption") == "room (0.50, 0.50, 0.00) to (4.50, 4.50, 3.60) m"
    assert_drawn_at(page, lab, "robot-1", earlier[-1])
    assert page.locator('#map .device[data-device="robot-1"] .trail-point').count() == 2

    with page.expect_response("**/v1/locate") as response:
        page.set_input_files("#photo", str(lab["photos"][3]))
    chosen = response.value.json()
    assert response.value.status == 200 and chosen["device"] == "browser"
    assert_drawn_at(page, lab, "browser", chosen)
    assert page.inner_text("#result").startswith(f"{lab['photos'][3].name}: ok at")

    # Dropped on the page, as a person drops a file.
    encoded = base64.b64encode(lab["photos"][4].read_bytes()).decode()
    with page.expect_response("**/v1/locate") as response:
        page.evaluate(
            """(data) => {
            const bytes = Uint8Array.from(atob(data), (c) => c.charCodeAt(0));
            const transfer = new DataTransfer();
            transfer.items.add(new File([bytes], "dropped.jpg", {type: "image/jpeg"}));
            document.dispatchEvent(new DragEvent("drop", {dataTransfer: transfer, bubbles: true}));
        }""",
            encoded,
        )
    dropped = response.value.json()
    assert_drawn_at(page, lab, "browser", dropped)
    assert page.locator('#map .device[data-device="browser"] .trail-point').count() == 1

    # Located by another client: on the map from the feed alone.
    live = post(service, lab["photos"][5], "phone-2")
    assert_drawn_at(page, lab, "phone-2", live)
    assert page.inner_text("#feed-state") == "live"
    assert page.locator("#devices tbody tr").count() == 3

    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTEFACTS / "service_page.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 20_000
    print(f"screenshot: {shot}")

    # Not a photo: the page says what the service said.
    page.set_input_files("#photo", files=[{"name": "notes.jpg", "mimeType": "image/jpeg", "buffer": b"notes"}])
    page.wait_for_function("document.querySelector('#result').dataset.status === 'error'")
    assert page.inner_text("#result").startswith("notes.jpg: HTTP 415: notes.jpg is not a JPEG or PNG photo")
    page.close()
