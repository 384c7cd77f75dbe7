"""The dashboard's web app: the page, its static files and a read-only JSON API.

The app serves exactly three things: `/` (the page), `/static/...` (files of the package's
`static` folder, and only those: any path that leaves it is 404) and `/api/...`. Every
request opens the folder's store read-only (SQLite `mode=ro`), so the app can never write
a record, and a run in progress is seen as it grows. `/api/live` is a websocket that
pushes each generation as the run records it.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Sequence
from pathlib import Path

from starlette.applications import Starlette
from starlette.datastructures import MutableHeaders
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from starlette.websockets import WebSocket, WebSocketDisconnect

from embevo.monitor.dashboard import views
from embevo.monitor.store import STORE_NAME, Records, Store, StoreError
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

STATIC = Path(__file__).resolve().parent / "static"
POLL_SECONDS = 0.25
"""How often the live socket looks for a newly recorded generation."""
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; style-src 'self' 'unsafe-inline'; "
                               "img-src 'self' data:; connect-src 'self'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}
"""The page may load only what this app serves: nothing from anywhere else."""


class DashboardError(ValueError):
    """A folder the dashboard cannot show; the message is one line."""


def folder_kind(folder: Path) -> str:
    """"run" or "sweep", by the store the folder holds."""
    if (folder / STORE_NAME).is_file():
        return "run"
    if (folder / SWEEP_STORE_NAME).is_file():
        return "sweep"
    raise DashboardError(f"{folder} holds no run ({STORE_NAME}) and no sweep "
                         f"({SWEEP_STORE_NAME})")


def store_opener(folder: Path) -> Callable[[], Records]:
    """A function that opens the folder's store read-only, checked once here so that a
    folder that is not a run fails before the server starts."""
    kind = folder_kind(folder)
    opener = (lambda: Store.open_readonly(folder / STORE_NAME)) if kind == "run" else (
        lambda: SweepStore.open_readonly(folder / SWEEP_STORE_NAME))
    try:
        store = opener()
        try:
            store.check_whole()
        finally:
            store.close()
    except StoreError as error:
        raise DashboardError(str(error)) from None
    return opener


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1", "[::1]")


def create_app(folder: Path, hosts: Sequence[str] = LOOPBACK_NAMES) -> Starlette:
    """The app for the run or sweep in `folder` (a `DashboardError` if it holds neither),
    answering only requests addressed to one of `hosts` (the Host header): a page of
    another site that points its own name at this address (DNS rebinding) gets 400."""
    folder = Path(folder)
    open_store = store_opener(folder)
    api = Answers(open_store)

    async def page(request: Request) -> Response:
        return FileResponse(STATIC / "index.html")

    if folder_kind(folder) == "run":
        routes = [Route("/api/summary", api.endpoint(views.run_summary)),
                  Route("/api/generations",
                        api.endpoint(_generations, "replicate", "start", "stop")),
                  Route("/api/season", api.endpoint(views.season, "replicate", "generation")),
                  Route("/api/mating", api.endpoint(views.mating, "replicate", "generation")),
                  Route("/api/robot",
                        api.endpoint(views.robot, "replicate", "generation", "robot")),
                  WebSocketRoute("/api/live", api.live)]
    else:
        routes = [Route("/api/summary", api.endpoint(views.sweep_summary))]
    app = Starlette(routes=[Route("/", page), *routes,
                            Mount("/static", StaticFiles(directory=STATIC), name="static")],
                    middleware=[Middleware(SecurityHeaders),
                                Middleware(TrustedHostMiddleware, allowed_hosts=list(hosts))])
    app.state.open_store, app.state.folder = open_store, folder
    return app


class Answers:
    """The API on one folder's store: each answer opens the store read-only for itself
    alone, in the worker thread that reads it (a SQLite connection stays in its thread),
    and closes it after."""

    def __init__(self, open_store: Callable[[], Records]) -> None:
        self.open_store = open_store

    def within(self, read: Callable[..., dict | None], *args: int) -> dict | None:
        """`read(store, *args)` on a store opened for this call alone, in one snapshot of
        it (a run in progress adds generations meanwhile)."""
        store = self.open_store()
        try:
            with store.snapshot():
                return read(store, *args)
        finally:
            store.close()

    def endpoint(self, read: Callable[..., dict], *names: str) -> Callable:
        """A route answering `read(store, *those query integers)` as JSON: 400 for a bad
        integer, 404 for what the records do not hold, 503 for a store that cannot be
        read just now."""
        async def answer(request: Request) -> Response:
            try:
                args = [integer(request, name) for name in names]
            except ValueError as error:
                return JSONResponse({"error": str(error)}, status_code=400)
            try:
                body = await asyncio.to_thread(self.within, read, *args)
            except views.NotFound as error:
                return JSONResponse({"error": str(error)}, status_code=404)
            except StoreError as error:
                return JSONResponse({"error": str(error)}, status_code=503)
            return JSONResponse(body)
        return answer

    async def live(self, socket: WebSocket) -> None:
        """Push each new page of generations of one replicate as the run records it."""
        await socket.accept()
        try:
            replicate = whole("replicate", socket.query_params.get("replicate", "0"))
            sent = whole("after", socket.query_params.get("after", "0"))
        except ValueError:
            await socket.close(code=1003)
            return
        closed = asyncio.ensure_future(until_closed(socket))
        try:
            while not closed.done():
                try:
                    page = await asyncio.to_thread(self.within, news, replicate, sent)
                except StoreError:
                    page = None  # the writer is switching journal modes as it closes
                if page is not None and not closed.done():
                    await socket.send_json(page)
                    sent = page["stop"]
                await asyncio.wait([closed], timeout=POLL_SECONDS)
        except (WebSocketDisconnect, OSError, RuntimeError, views.NotFound):
            return  # the page went away (or the server is stopping): nothing to keep
        finally:
            closed.cancel()


def news(store: Records, replicate: int, sent: int) -> dict | None:
    """The generations of `replicate` recorded after the first `sent`; None if none."""
    done = views.generations_done(store, replicate)
    return views.generations(store, replicate, sent, done) if done > sent else None


class SecurityHeaders:
    """ASGI middleware: SECURITY_HEADERS on every HTTP response."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def sending(message: Message) -> None:
            if message["type"] == "http.response.start":
                MutableHeaders(scope=message).update(SECURITY_HEADERS)
            await send(message)

        await self.app(scope, receive, sending)


def _generations(store: Store, replicate: int, start: int, stop: int) -> dict:
    return views.generations(store, replicate, start, None if stop < 0 else stop)


async def until_closed(socket: WebSocket) -> None:
    """Returns when the socket closes: the page went away, or the server is stopping (it
    closes every socket then; a page never sends anything on it)."""
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while (await socket.receive())["type"] != "websocket.disconnect":
            pass


DEFAULTS = {"replicate": 0, "start": 0, "stop": -1}


def integer(request: Request, name: str) -> int:
    """Query parameter `name` as a whole number (a ValueError naming it otherwise)."""
    raw = request.query_params.get(name)
    if raw is None:
        if name in DEFAULTS:
            return DEFAULTS[name]
        raise ValueError(f"{name} is missing (a whole number)")
    return whole(name, raw)


MAX_QUERY = 2**31 - 1
"""The largest number a query may hold: more than any run has replicates, generations or
robots, and well inside what SQLite's integers carry."""


def whole(name: str, raw: str) -> int:
    """A query value as a whole number within -1..MAX_QUERY (-1 only for `stop`); a
    ValueError naming the parameter and the allowed values otherwise."""
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(f"{name} must be a whole number, got {raw[:40]!r}") from None
    low = -1 if name == "stop" else 0
    if not low <= value <= MAX_QUERY:
        raise ValueError(f"{name} must be within {low}..{MAX_QUERY}, got {raw[:40]}")
    return value
