"""What the service's routes (`app`) share: the feeds' end on stop and their change notices, the
checks of a request's device, bounds and camera, the guard of tokens and body sizes, and the
answers that refuse a request."""

from __future__ import annotations

import asyncio
import dataclasses
import hmac
import re
import signal
import threading
from typing import Any

from fastapi import HTTPException
from fastapi.responses import JSONResponse

from . import schema

# A device id: what a robot or a phone calls itself, short and printable.
DEVICE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._:@-]{0,63}")

# Paths a client may reach without the token: the page (which asks for it), its files, the
# health check of a load balancer, and the API's description.
_OPEN = ("/", "/healthz", "/openapi.json")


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
    corners = [luminaire.vertices_world for luminaire in site.luminaires.values()]
    points = np.vstack([site.beacon_positions.reshape(-1, 3), *corners])
    return {"min": (points.min(axis=0) - 0.5).tolist(), "max": (points.max(axis=0) + 0.5).tolist(), "given": False}


def _camera(camera) -> dict:
    values = dataclasses.asdict(camera)
    values["dist"] = None if camera.dist is None else list(camera.dist)
    return values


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


_REFUSALS: dict[int | str, dict[str, Any]] = {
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
