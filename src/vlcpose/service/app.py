"""The HTTP service: the API under /v1 (its schema at /openapi.json), /healthz, and the live map at /.

`create_app(settings)` builds the FastAPI application; `from_environment()` builds it from the
VLCPOSE_ variables, for `uvicorn --factory vlcpose.service.app:from_environment --workers N`
(several server processes: give them one --db to share the devices and the feed).
"""

from __future__ import annotations

import asyncio
import json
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
from .routes_support import _LOCATE_BODY, _REFUSALS, _bounds, _camera, _Changes, _device, _end_feeds_on_stop, _Guard
from .settings import Settings, settings_from_environment
from .store import open_store
from .worker import WorkerConfig

STATIC = Path(__file__).resolve().parent / "static"
# The feed: a store shared through a database is read this often (s) for the other processes'
# poses, and every feed looks this often whether the service is stopping; an idle stream carries
# a comment this often (s), so that proxies keep it open.
FEED_POLL_S, FEED_KEEPALIVE_S = 0.5, 15.0
_JPEG, _PNG = b"\xff\xd8\xff", b"\x89PNG\r\n\x1a\n"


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
    # Starlette's stubs type a handler as taking any Exception; one for a subclass is what it runs.
    app.add_exception_handler(RequestValidationError, _invalid)  # type: ignore[arg-type]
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


async def _disconnected(request: Request) -> None:
    """Returns when the client closes the connection (the body has been read: the server's next
    message is that)."""
    while (await request.receive())["type"] != "http.disconnect":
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
