"""The HTTP service: the API under /v1 (its schema at /openapi.json), /healthz, and the live map at /.

`create_app(settings)` builds the FastAPI application; `from_environment()` builds it from the
VLCPOSE_ variables, for `uvicorn --factory vlcpose.service.app:from_environment --workers N`
(several server processes: give them one --db to share the devices and the feed).
"""

from __future__ import annotations

import asyncio
import dataclasses
import hmac
import json
import re
import signal
import tempfile
import threading
import time
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, HTTPException, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, StreamingResponse
from fastapi.staticfiles import StaticFiles

from . import schema
from .pool import Busy, WorkerPool
from .settings import Settings, settings_from_environment
from .store import open_store
from .worker import WorkerConfig

STATIC = Path(__file__).resolve().parent / "static"
# A device id: what a robot or a phone calls itself, short and printable.
DEVICE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._:@-]{0,63}")
# The feed: a store shared through a database is read this often (s) for the other processes'
# poses, and every feed looks this often whether the service is stopping; an idle stream carries
# a comment this often (s), so that proxies keep it open.
FEED_POLL_S, FEED_KEEPALIVE_S = 0.5, 15.0
_JPEG, _PNG = b"\xff\xd8\xff", b"\x89PNG\r\n\x1a\n"
# Paths a client may reach without the token: the page (which asks for it), its files, the
# health check of a load balancer, and the API's description.
_OPEN = ("/", "/healthz", "/openapi.json")


def from_environment() -> FastAPI:
    """The application of the VLCPOSE_ variables (`settings.ENVIRONMENT`)."""
    return create_app(settings_from_environment())


def create_app(settings: Settings, announce=None) -> FastAPI:
    """The service of `settings`; `announce()` is called once its solver processes are ready."""
    import vlcpose
    from vlcpose.io import load_camera

    # Read here too, so that a bad file stops the service before it binds, naming the file.
    site = vlcpose.Site.load(settings.site)
    camera = load_camera(settings.camera)
    store = open_store(settings.db)
    changes = _Changes()
    folder = tempfile.TemporaryDirectory(prefix="vlcpose-serve-")
    config = WorkerConfig(
        str(Path(settings.site).resolve()),
        str(Path(settings.camera).resolve()),
        folder.name,
        settings.position_sigma,
        settings.calibration_px,
    )
    pool = WorkerPool(config, settings.workers, settings.queue, settings.timeout)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        try:
            await pool.start()
            _end_feeds_on_stop(app.state.stopping)
            if announce is not None:
                announce()
            yield
        finally:
            await pool.close()
            store.close()
            folder.cleanup()

    app = FastAPI(
        title="vlcpose",
        version=vlcpose.__version__,
        lifespan=lifespan,
        # FastAPI's documentation pages load their scripts from a CDN: none here, the
        # schema is at /openapi.json.
        docs_url=None,
        redoc_url=None,
        description="Camera poses from photos of a site's tone beacons, and from known points"
        " (vlcpose.locate_image, vlcpose.solve_points); the devices' last poses and a live"
        " feed of every new one. Frames and units: world Z up, metres, radians; rotation"
        " world_from_camera (docs/conventions.md).",
    )
    app.add_middleware(_Guard, token=settings.token, max_body=settings.max_body)
    app.add_exception_handler(RequestValidationError, _invalid)
    # Set when the server is told to stop (`_end_feeds_on_stop`): the feeds end, so that the
    # server's wait for its open connections does not last until a grace period (or forever).
    app.state.pool, app.state.store, app.state.stopping = pool, store, threading.Event()

    async def stored(call, *args):
        # SQLite waits on the disk and on other processes' writes: in a thread, off the loop.
        return await asyncio.to_thread(call, *args) if store.persistent else call(*args)

    async def submit(kind: str, payload: dict, request: Request):
        job = asyncio.ensure_future(pool.submit(kind, payload))
        gone = asyncio.ensure_future(_disconnected(request))
        try:
            await asyncio.wait((job, gone), return_when=asyncio.FIRST_COMPLETED)
        finally:
            gone.cancel()
        if not job.done():
            # Its client went away: the request leaves the queue unsolved (or its answer is dropped).
            job.cancel()
            raise HTTPException(499, "the client closed the connection before the answer")
        try:
            reply = job.result()
        except Busy as busy:
            raise HTTPException(
                503, f"{busy.reason}: retry after {busy.retry_after} s", headers={"Retry-After": str(busy.retry_after)}
            ) from None
        if reply.status != 200:
            # A 503 here is a stopping service's: another behind the same address may answer.
            retry = {"Retry-After": "1"} if reply.status == 503 else None
            raise HTTPException(reply.status, reply.value, headers=retry)
        return reply

    @app.get("/", include_in_schema=False)
    async def page():
        return FileResponse(STATIC / "index.html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/healthz", response_model=schema.Health, summary="Whether the solver processes are up")
    async def healthz():
        status = pool.status()
        state = "ok" if status["ready"] == status["workers"] else "degraded" if status["ready"] else "starting"
        answer = {
            "status": state,
            "version": vlcpose.__version__,
            "store": "sqlite" if store.persistent else "memory",
            **status,
        }
        return JSONResponse(answer, status_code=200 if status["ready"] else 503)

    bounds = _bounds(site, settings.bounds)
    site_answer = {"site": site.to_dict(), "bounds": bounds, "camera": _camera(camera)}

    @app.get("/v1/site", response_model=schema.SiteAnswer, summary="The site map, the room and the camera")
    async def get_site():
        return JSONResponse(site_answer)

    @app.get("/v1/devices", response_model=schema.DevicesAnswer, summary="Each device's last pose and trail")
    async def devices():
        last = await stored(store.last_id)
        return JSONResponse({"devices": await stored(store.devices), "last_id": last})

    @app.post(
        "/v1/locate",
        response_model=schema.LocateAnswer,
        openapi_extra=_LOCATE_BODY,
        responses=_REFUSALS | {415: {"model": schema.Refusal, "description": "not a JPEG or PNG photo"}},
        summary="The pose from a photo of the site's tone beacons",
    )
    async def locate(
        request: Request,
        device: str | None = Query(
            None, description="the device that took the photo (its last pose is kept and fed live)"
        ),
    ):
        began = time.perf_counter()
        photo, name, camera_file, form_device = await _upload(request)
        received = time.perf_counter()
        device = _device(form_device if form_device is not None else device)
        reply = await submit("locate", {"photo": photo, "name": name, "camera": camera_file}, request)
        answer = reply.value
        entry = None
        if answer["position"] is not None:
            entry = await stored(store.add, device, time.time(), answer)
            changes.notify()
        timings = {"receive_s": received - began, **reply.timings, "total_s": time.perf_counter() - began}
        return JSONResponse(
            {**answer, "device": device, "id": None if entry is None else entry["id"], "timings": timings}
        )

    @app.post(
        "/v1/solve",
        response_model=schema.SolveAnswer,
        responses=_REFUSALS,
        summary="The pose from known points (vlcpose.solve_points)",
    )
    async def solve(arguments: schema.SolveRequest, request: Request):
        began = time.perf_counter()
        reply = await submit("solve", arguments.model_dump(exclude_none=True), request)
        return JSONResponse({**reply.value, "timings": {**reply.timings, "total_s": time.perf_counter() - began}})

    @app.get(
        "/v1/feed",
        summary="Every new pose, live (server-sent events)",
        response_class=StreamingResponse,
        responses={
            200: {
                "content": {"text/event-stream": {}},
                "description": "`event: pose`, `id: N`, `data:` a pose record (as /v1/devices')",
            }
        },
    )
    async def feed(
        request: Request,
        after: int | None = Query(
            None, description="start after this record id (default: the newest; also the Last-Event-ID header)"
        ),
    ):
        if after is None:
            resumed = request.headers.get("last-event-id", "")
            after = int(resumed) if resumed.isdigit() else await stored(store.last_id)
        return StreamingResponse(
            _events(after, stored, store, changes, app.state.stopping),
            media_type="text/event-stream",
            headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        )

    return app


async def _events(after: int, stored, store, changes, stopping: threading.Event):
    last, quiet_since = after, time.monotonic()
    yield "retry: 2000\n\n"
    while not stopping.is_set():
        records = await stored(store.since, last)
        for entry in records:
            last = entry["id"]
            yield f"id: {last}\nevent: pose\ndata: {json.dumps(entry)}\n\n"
        if records:
            quiet_since = time.monotonic()
            continue
        await changes.wait(FEED_POLL_S)
        if time.monotonic() - quiet_since >= FEED_KEEPALIVE_S:
            yield ": keep-alive\n\n"
            quiet_since = time.monotonic()


def _end_feeds_on_stop(stopping: threading.Event) -> None:
    """Sets `stopping` on SIGINT and SIGTERM, then lets the server's own handlers (uvicorn's, in
    place by the application's startup) stop it. Uvicorn waits for open connections before the
    application hears of the stop, and a feed never ends by itself."""
    if threading.current_thread() is not threading.main_thread():
        return
    for number in (signal.SIGINT, signal.SIGTERM):
        previous = signal.getsignal(number)

        def handler(signum, frame, previous=previous):
            stopping.set()
            if callable(previous):
                previous(signum, frame)
            elif previous == signal.SIG_DFL:
                signal.signal(signum, signal.SIG_DFL)
                signal.raise_signal(signum)

        signal.signal(number, handler)


async def _disconnected(request: Request) -> None:
    """Returns when the client closes the connection (the body has been read: the server's next
    message is that)."""
    while (await request.receive())["type"] != "http.disconnect":
        pass


class _Changes:
    """Wakes the feeds of this process when a pose is added."""

    def __init__(self):
        self._event = asyncio.Event()

    def notify(self) -> None:
        self._event.set()
        self._event = asyncio.Event()

    async def wait(self, timeout: float) -> None:
        try:
            await asyncio.wait_for(self._event.wait(), timeout)
        except TimeoutError:
            pass


async def _upload(request: Request):
    """(photo bytes, its name for messages, (camera file name, bytes) or None, device or None)
    of a photo body or a multipart form (photo, device, camera)."""
    content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    body = await request.body()
    camera, device = None, None
    if content_type == "multipart/form-data":
        form = await request.form()
        try:
            photo = form.get("photo")
            if photo is None or isinstance(photo, str):
                raise HTTPException(422, 'the form has no photo: send the image as a file part named "photo"')
            content, name = await photo.read(), photo.filename or "photo"
            part = form.get("camera")
            if isinstance(part, str):
                camera = ("camera", part.encode())
            elif part is not None:
                camera = (part.filename or "camera", await part.read())
            value = form.get("device")
            device = value if isinstance(value, str) else None
        finally:
            await form.close()
    else:
        content, name = body, "the body"
    if not content:
        raise HTTPException(422, f"{name} is empty: send a JPEG or PNG photo")
    if not content.startswith((_JPEG, _PNG)):
        raise HTTPException(415, f"{name} is not a JPEG or PNG photo (it starts with {content[:8]!r})")
    return content, name, camera, device


def _device(device: str | None) -> str | None:
    if device is None or device == "":
        return None
    if not DEVICE_ID.fullmatch(device):
        raise HTTPException(
            422,
            f"device {device[:80]!r} is not a device id: 1-64 letters, digits and . _ : @ -,"
            " starting with a letter or a digit",
        )
    return device


def _bounds(site, given) -> dict:
    """The room of the map: the one given, else the site's beacons and luminaires padded by 0.5 m."""
    import numpy as np

    if given is not None:
        return {"min": list(map(float, given[0])), "max": list(map(float, given[1])), "given": True}
    points = [site.beacon_positions.reshape(-1, 3)]
    points += [luminaire.vertices_world for luminaire in site.luminaires.values()]
    points = np.vstack(points)
    return {"min": (points.min(axis=0) - 0.5).tolist(), "max": (points.max(axis=0) + 0.5).tolist(), "given": False}


def _camera(camera) -> dict:
    values = dataclasses.asdict(camera)
    values["dist"] = None if camera.dist is None else list(camera.dist)
    return values


async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
    """A body that is not JSON (400) or not the JSON the endpoint takes (422), on one line."""
    errors = exc.errors()
    first = errors[0] if errors else {}
    if first.get("type") == "json_invalid":
        error = first.get("ctx", {}).get("error", "not JSON")
        return JSONResponse({"detail": f"malformed JSON: {error} at character {first['loc'][-1]}"}, status_code=400)
    content_type = request.headers.get("content-type", "")
    if first.get("loc") == ("body",) and "json" not in content_type:
        return JSONResponse(
            {
                "detail": f"the body must be JSON (Content-Type: application/json), got"
                f" {content_type or 'no Content-Type'}"
            },
            status_code=415,
        )
    where = ".".join(str(part) for part in first.get("loc", ()))
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return JSONResponse({"detail": f"{where}: {first.get('msg', 'invalid')}{more}"}, status_code=422)


class _Guard:
    """The bearer token of /v1/ and the body limit of every request, before the body is read:
    401 without the token, 413 past the limit (told by Content-Length, or counted as it comes)."""

    def __init__(self, app, token: str | None, max_body: int):
        self.app, self.token, self.max_body = app, token, max_body

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {key.decode("latin-1").lower(): value.decode("latin-1") for key, value in scope["headers"]}
        path = scope["path"]
        if self.token is not None and not (path in _OPEN or path.startswith("/static/")):
            given = headers.get("authorization", "")
            scheme, _, credential = given.partition(" ")
            if scheme.lower() != "bearer" or not hmac.compare_digest(credential.strip().encode(), self.token.encode()):
                reason = "wrong bearer token" if given else "no bearer token"
                response = JSONResponse(
                    {"detail": f"{reason}: send the header Authorization: Bearer TOKEN (the service's --token)"},
                    status_code=401,
                    headers={"WWW-Authenticate": "Bearer"},
                )
                return await response(scope, receive, send)
        length = headers.get("content-length", "")
        if length.isdigit() and int(length) > self.max_body:
            return await _too_large(self.max_body)(scope, receive, send)
        counted = 0

        async def limited():
            nonlocal counted
            message = await receive()
            if message["type"] == "http.request":
                counted += len(message.get("body", b""))
                if counted > self.max_body:
                    raise HTTPException(413, _too_large_reason(self.max_body))
            return message

        return await self.app(scope, limited, send)


def _too_large_reason(limit: int) -> str:
    return f"the body is larger than the service's limit of {limit / 1e6:g} MB (vlcpose serve --max-body-mb)"


def _too_large(limit: int) -> JSONResponse:
    return JSONResponse({"detail": _too_large_reason(limit)}, status_code=413)


_REFUSALS = {
    400: {"model": schema.Refusal, "description": "malformed JSON or form"},
    401: {"model": schema.Refusal, "description": "no or wrong bearer token (--token)"},
    413: {"model": schema.Refusal, "description": "body over the limit (--max-body-mb)"},
    422: {"model": schema.Refusal, "description": "input the library refuses: the reason on one line"},
    500: {"model": schema.Refusal, "description": "a solver process failed or died (it is replaced)"},
    503: {"model": schema.Refusal, "description": "the queue is full: retry after the Retry-After header's seconds"},
    504: {"model": schema.Refusal, "description": "the request took longer than the service's --timeout"},
}

_LOCATE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
            "image/png": {"schema": {"type": "string", "format": "binary"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["photo"],
                    "properties": {
                        "photo": {"type": "string", "format": "binary", "description": "the photo, JPEG or PNG"},
                        "device": {"type": "string", "description": "the device that took it (instead of ?device=)"},
                        "camera": {
                            "type": "string",
                            "format": "binary",
                            "description": "the device's camera file (any format vlcpose.io.load_camera reads),"
                            " if not the"
                            " service's",
                        },
                    },
                }
            },
        },
    }
}
