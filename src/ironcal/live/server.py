"""The live page's server (aiohttp): one WebSocket for the stream and the state, JSON over HTTP for actions.

Security, in :func:`guard` (every request, the WebSocket included): the ``Host`` header must name the
address the server is bound to (a DNS-rebinding page cannot reach it through another name); the random
token must be given (``?token=`` or the ``X-Ironcal-Token`` header; else 403); an ``Origin``, when a
browser sends one, must be this server's own (no cross-origin WebSocket or POST); bodies are at most
:data:`MAX_BODY_BYTES` and WebSocket messages :data:`MAX_WS_MESSAGE_BYTES`. No file name or path ever
comes from the browser: the server names what it writes, under its output folder. One page controls the
session at a time (the first connected; the next one takes over when it closes); the others are
read-only and told so, and their actions are refused (409).

The API (``docs/live.md``): ``GET /api/state``; ``POST /api/fit``, ``/api/save``, ``/api/send``,
``/api/clear``, ``/api/record/start``, ``/api/record/stop``, ``/api/export?format=NAME`` (only when
:mod:`ironcal.export` is installed); ``GET /api/download/calibration`` and ``/api/download/recording``.
"""

import asyncio
import json
import secrets
import time
from dataclasses import asdict, dataclass, field
from datetime import datetime
from importlib import resources
from pathlib import Path

import numpy as np
from aiohttp import WSMsgType, web

from ironcal.errors import IroncalError, flag_name
from ironcal.live import exporting, state
from ironcal.live.fitter import Fitter
from ironcal.live.link import LinkError, SerialLink
from ironcal.live.samples import Samples
from ironcal.serial.decoder import Counts

#: The page's updates: the state ten times a second, the cloud with every :data:`CLOUD_EVERY`-th of them.
UPDATE_INTERVAL_S = 0.1
CLOUD_EVERY = 3
#: The coverage and MotionCal's figures are recomputed at most this often (s).
FIGURES_INTERVAL_S = 1.0
#: Largest request body and WebSocket message accepted, bytes (the page sends no more than a few dozen).
MAX_BODY_BYTES = 1024
MAX_WS_MESSAGE_BYTES = 1024
#: Pages connected at once at most (one controls, the others watch).
MAX_CLIENTS = 8
#: How long an action that goes through the port's thread may take before it is given up (s).
ACTION_TIMEOUT_S = 30.0
STATIC_FILES = {"live.js": "text/javascript", "cloud.js": "text/javascript", "live.css": "text/css"}


def static_dir() -> Path:
    """The folder of the page's own files (package data)."""
    return Path(str(resources.files("ironcal.live") / "static"))


def plotly_js() -> Path:
    """plotly.js as the installed ``plotly`` Python package ships it (served locally: no network)."""
    import plotly

    return Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


class LatencyStats:
    """Sample-arrival-to-page latencies in 1 ms bins up to 10 s (constant memory for any session length)."""

    MAX_MS = 10_000

    def __init__(self):
        self.counts = np.zeros(self.MAX_MS + 1, dtype=np.int64)

    def add(self, seconds: np.ndarray) -> None:
        ms = np.clip(np.rint(np.asarray(seconds) * 1000.0), 0, self.MAX_MS).astype(int)
        self.counts += np.bincount(ms, minlength=self.MAX_MS + 1)

    def summary(self) -> dict:
        n = int(self.counts.sum())
        if n == 0:
            return {"n": 0, "median": None, "p95": None, "max": None}
        cum = np.cumsum(self.counts)
        return {
            "n": n,
            "median": int(np.searchsorted(cum, 0.5 * n)),
            "p95": int(np.searchsorted(cum, 0.95 * n)),
            "max": int(np.flatnonzero(self.counts)[-1]),
        }


@dataclass(eq=False)
class Client:
    """A connected page: its id, whether it controls the session, the newest update waiting for it."""

    ws: web.WebSocketResponse
    id: str = field(default_factory=lambda: secrets.token_urlsafe(8))
    control: bool = False
    pending: str | None = None
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    last_ack: int = 0  # the last update it acknowledged (samples before it joined are not counted)
    joined: int = 0  # the update current when it connected


def _error(status: int, message: str, hint: str | None = None) -> web.Response:
    return web.json_response({"error": message, "hint": hint}, status=status)


class LiveServer:
    """The session behind the page: the port's link, the samples, the fitter, the connected pages."""

    def __init__(
        self,
        link: SerialLink,
        samples: Samples,
        fitter: Fitter,
        output_dir: Path,
        token: str | None = None,
        on_event=None,
    ):
        self.link, self.samples, self.fitter = link, samples, fitter
        self.output_dir = Path(output_dir)
        self.token = token or secrets.token_urlsafe(24)
        self.allowed_hosts: set[str] = set()
        self.clients: list[Client] = []
        self.saved: list[str] = []  # calibration files written, in order
        self.latency = LatencyStats()
        self.on_event = on_event or (lambda text: None)
        self._seq = 0
        self._tick_n = 0
        self._tick_generation = 0
        self._arrivals: dict[int, np.ndarray] = {}
        self._figures: dict = {}
        self._figures_at = -1e9
        self._figures_key: tuple | None = None
        self._fit_task: asyncio.Task | None = None
        self._ticker: asyncio.Task | None = None
        self._index = (static_dir() / "index.html").read_text(encoding="utf-8")

    # ------------------------------------------------------------------ the app

    def app(self) -> web.Application:
        app = web.Application(middlewares=[self.guard], client_max_size=MAX_BODY_BYTES)
        app.add_routes(
            [
                web.get("/", self.index),
                web.get("/static/{name}", self.static),
                web.get("/ws", self.websocket),
                web.get("/api/state", self.api_state),
                web.post("/api/fit", self.api_fit),
                web.post("/api/save", self.api_save),
                web.post("/api/send", self.api_send),
                web.post("/api/clear", self.api_clear),
                web.post("/api/record/start", self.api_record_start),
                web.post("/api/record/stop", self.api_record_stop),
                web.post("/api/export", self.api_export),
                web.get("/api/download/calibration", self.download_calibration),
                web.get("/api/download/recording", self.download_recording),
            ]
        )
        app.on_startup.append(self._startup)
        app.on_cleanup.append(self._cleanup)
        return app

    async def _startup(self, app) -> None:
        self._ticker = asyncio.create_task(self._tick_forever())

    async def _cleanup(self, app) -> None:
        for task in (self._ticker, self._fit_task):
            if task is not None:
                task.cancel()
        for client in list(self.clients):
            await client.ws.close()

    def allow(self, host: str, port: int) -> None:
        """Accept requests addressed to ``host:port`` (``Host`` header) and pages served from there (``Origin``)."""
        name = f"[{host}]" if ":" in host and not host.startswith("[") else host
        self.allowed_hosts.add(f"{name}:{port}".lower())

    @web.middleware
    async def guard(self, request: web.Request, handler):
        """Host, token, Origin and size checks on every request (403, or 413 for a body too large)."""
        host = (request.headers.get("Host") or "").lower()
        if host not in self.allowed_hosts:
            return web.Response(status=403, text="403: this server answers only at its own address (Host)\n")
        given = request.query.get("token") or request.headers.get("X-Ironcal-Token") or ""
        if not secrets.compare_digest(given.encode(), self.token.encode()):
            return web.Response(status=403, text="403: a valid token is needed (open the URL ironcal live printed)\n")
        origin = request.headers.get("Origin")
        if origin is not None and origin.lower() not in {f"http://{h}" for h in self.allowed_hosts}:
            return web.Response(status=403, text="403: cross-origin requests are refused (Origin)\n")
        if (request.content_length or 0) > MAX_BODY_BYTES:
            return web.Response(status=413, text=f"413: requests carry at most {MAX_BODY_BYTES} bytes\n")
        return await handler(request)

    def _controls(self, request: web.Request) -> bool:
        """An action is allowed from the controlling page, or from anyone while no page is connected."""
        controller = next((c for c in self.clients if c.control), None)
        return controller is None or request.headers.get("X-Ironcal-Client") == controller.id

    def _refuse_viewer(self) -> web.Response:
        return _error(409, "another page controls this session: this one is read-only", "close the other tab")

    # ------------------------------------------------------------------ pages and files

    async def index(self, request: web.Request) -> web.Response:
        return web.Response(text=self._index.replace("__TOKEN__", self.token), content_type="text/html")

    async def static(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        if name == "plotly.min.js":
            return web.FileResponse(plotly_js(), headers={"Content-Type": "text/javascript"})
        if name not in STATIC_FILES:
            raise web.HTTPNotFound()
        return web.FileResponse(static_dir() / name, headers={"Content-Type": STATIC_FILES[name]})

    # ------------------------------------------------------------------ the WebSocket

    async def websocket(self, request: web.Request) -> web.StreamResponse:
        if len(self.clients) >= MAX_CLIENTS:
            return _error(503, f"{MAX_CLIENTS} pages are connected already")
        ws = web.WebSocketResponse(max_msg_size=MAX_WS_MESSAGE_BYTES, heartbeat=20, compress=False)
        await ws.prepare(request)
        client = Client(ws, control=not any(c.control for c in self.clients), last_ack=self._seq, joined=self._seq)
        self.clients.append(client)
        sender = asyncio.create_task(self._send_loop(client))
        try:
            await ws.send_json(
                {
                    "type": "hello",
                    "client": client.id,
                    "role": "control" if client.control else "view",
                    "cells": state.cells_json(),
                    "export_formats": exporting.formats(),
                    "update_interval_s": UPDATE_INTERVAL_S,
                }
            )
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                self._receive(client, msg.data)
        finally:
            sender.cancel()
            self.clients.remove(client)
            if client.control:
                await self._promote()
        return ws

    def _receive(self, client: Client, text: str) -> None:
        """The page's acknowledgement of an update: ``{"type": "ack", "seq": N, "t": ms since 1970}``."""
        try:
            msg = json.loads(text)
            seq, shown = int(msg["seq"]), float(msg["t"]) / 1000.0
        except (ValueError, KeyError, TypeError):
            return  # not an acknowledgement: ignored
        if msg.get("type") != "ack" or not client.last_ack < seq <= self._seq:
            return
        if client.control:
            for s in range(client.last_ack + 1, seq + 1):
                arrivals = self._arrivals.get(s)
                if arrivals is not None and len(arrivals):
                    self.latency.add(shown - arrivals)
        client.last_ack = seq

    async def _promote(self) -> None:
        if self.clients and not any(c.control for c in self.clients):
            nxt = self.clients[0]
            nxt.control = True
            await nxt.ws.send_json({"type": "role", "role": "control"})

    async def _send_loop(self, client: Client) -> None:
        """Send the newest update whenever there is one; a slow page skips updates instead of queueing them."""
        while True:
            await client.wake.wait()
            client.wake.clear()
            message, client.pending = client.pending, None
            if message is None or client.ws.closed:
                continue
            try:
                await client.ws.send_str(message)
            except (ConnectionError, RuntimeError):
                return  # the page went away; its handler cleans up

    # ------------------------------------------------------------------ the updates

    async def _tick_forever(self) -> None:
        while True:
            started = time.monotonic()
            try:
                self._tick()
            except Exception as exc:  # a bug in the page's state: keep serving, say so once a tick
                self.on_event(f"internal error building the page's state: {type(exc).__name__}: {exc}")
            await asyncio.sleep(max(0.0, UPDATE_INTERVAL_S - (time.monotonic() - started)))

    def _tick(self) -> None:
        n = len(self.samples)
        if self.fitter.due(n) and (self._fit_task is None or self._fit_task.done()):
            self._fit_task = asyncio.create_task(self._fit())
        generation = self.samples.generation
        if generation != self._tick_generation or n < self._tick_n:
            self._tick_generation, self._tick_n = generation, 0
        self._seq += 1
        self._arrivals[self._seq] = self.samples.arrivals(self._tick_n)  # the samples new in this update
        self._arrivals.pop(self._seq - 64, None)
        self._tick_n = n
        if not self.clients:
            return
        update = {"type": "update", "seq": self._seq, "state": self.state()}
        if self._seq % CLOUD_EVERY == 0 or any(c.last_ack == c.joined for c in self.clients):
            update["cloud"] = state.cloud_json(self.samples.rows(state.cloud_index(n)))
        message = json.dumps(update, separators=(",", ":"))
        for client in self.clients:
            client.pending = message
            client.wake.set()

    def _figures_now(self) -> dict:
        rec = self.link.recorder
        fit = self.fitter.shown
        key = (self.samples.generation, None if fit is None else fit.id)
        now = time.monotonic()
        if key == self._figures_key and now - self._figures_at < FIGURES_INTERVAL_S:
            return self._figures
        rows = self.samples.thinned(state.FIGURE_SAMPLES)
        basis = state.fit_basis(fit) or state.sphere_basis(rows.mag[~rows.hofl])
        tracker_last = rec.tracker.last if rec is not None else None
        hello = rec.decoder.hello if rec is not None else None
        frame = fit.calibration.extra.get("frame") if fit is not None and fit.calibration is not None else None
        self._figures = state.figures_json(rows, basis, tracker_last if len(rows.index) else None, hello, frame)
        self._figures["basis"] = None if basis is None else basis.kind
        self._figures_key, self._figures_at = key, now
        return self._figures

    def state(self) -> dict:
        """The session's state: the object ``GET /api/state`` returns (``docs/live.md``)."""
        link, rec = self.link, self.link.recorder
        counts = rec.decoder.counts if rec is not None else Counts()
        hello = rec.decoder.hello if rec is not None else None
        fit = self.fitter.shown
        figures = self._figures_now()
        last = self.samples.rows(np.arange(max(len(self.samples) - 1, 0), len(self.samples)))
        basis = state.fit_basis(fit)
        return {
            "version": 1,
            "n_samples": len(self.samples),
            "rate_hz": rec.status.rate_hz if rec is not None else 0.0,
            "lost": counts.missing,
            "corrupt": counts.corrupt,
            "counts": asdict(counts),
            "units": rec.decoder.mag_units if rec is not None and rec.decoder.format else None,
            **{
                k: figures[k]
                for k in ("coverage_percent", "coverage_basis", "coverage_frame", "turn_next", "direction")
            },
            "empty_cells": figures["empty_cells"],
            "cell_counts": figures["cell_counts"],
            "fit": state.fit_json(fit, now_unix=time.time()),
            "fit_status": state.fit_status_json(self.fitter.last, self.fitter.running),
            "motioncal": figures["motioncal"],
            "heading": state.heading_json(last, basis, fit, hello),
            "port": {
                "name": link.path,
                "status": link.status(),
                "format": rec.decoder.format if rec is not None else None,
                "firmware": hello.firmware if hello else None,
                "imu_id": hello.imu_id if hello else None,
                "waiting": link.waiting,
                "error": link.error,
                "reconnects": rec.status.reconnects if rec is not None else 0,
            },
            "recording": link.recording_info(rec),
            "events": list(link.events)[-8:],
            "saved": self.saved[-5:],
            "session_full": self.samples.dropped > 0,
            "latency_ms": self.latency.summary(),
            "clients": len(self.clients),
        }

    # ------------------------------------------------------------------ the actions

    async def _fit(self):
        rec = self.link.recorder
        n = len(self.samples)
        rows = self.samples.thinned(self.fitter.max_samples)
        units = rec.decoder.mag_units if rec is not None else "uT"
        return await self.fitter.fit(rows, units, self.samples.generation, n)

    async def _through_link(self, fn):
        """Run ``fn(recorder)`` in the port's thread; (result, None) or (None, an error response)."""
        try:
            return await asyncio.wait_for(asyncio.wrap_future(self.link.call(fn)), ACTION_TIMEOUT_S), None
        except LinkError as exc:
            return None, _error(409, str(exc))
        except IroncalError as exc:
            message, hint = exc.render(flag_name)
            return None, _error(502, message, hint)
        except TimeoutError:
            return None, _error(504, f"the port's thread did not answer within {ACTION_TIMEOUT_S:g} s")

    async def api_state(self, request: web.Request) -> web.Response:
        return web.json_response(self.state())

    async def api_fit(self, request: web.Request) -> web.Response:
        if not self._controls(request):
            return self._refuse_viewer()
        if len(self.samples) < 10:
            return _error(409, f"{len(self.samples)} samples are too few to fit", "turn the device for a while")
        result = await self._fit()
        if result.calibration is None:
            return web.json_response({"fit": None, "error": result.error, "hint": result.hint}, status=422)
        return web.json_response({"fit": state.fit_json(result, now_unix=time.time())})

    def _shown_calibration(self):
        fit = self.fitter.shown
        return None if fit is None else fit.calibration

    def _name(self, stem: str, suffix: str) -> Path:
        """A new file name in the output folder, chosen here: ``stem-YYYYmmdd-HHMMSS[-k]suffix``."""
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        for k in range(1, 1000):
            path = self.output_dir / (f"{stem}-{stamp}{suffix}" if k == 1 else f"{stem}-{stamp}-{k}{suffix}")
            if not path.exists():
                return path
        raise web.HTTPConflict(text="no free file name")

    async def api_save(self, request: web.Request) -> web.Response:
        if not self._controls(request):
            return self._refuse_viewer()
        fit = self.fitter.shown
        cal = None if fit is None else fit.calibration
        if fit is None or cal is None:
            return _error(409, "no fit yet: nothing to save", "turn the device until a fit appears, or press Fit now")
        path = self._name("calibration", ".json")
        try:
            cal.save(path)
        except IroncalError as exc:
            message, hint = exc.render(flag_name)
            return _error(500, message, hint)
        self.saved.append(str(path))
        self.on_event(f"saved the calibration to {path}")
        return web.json_response({"path": str(path), "download": "/api/download/calibration", "fit_id": fit.id})

    async def api_send(self, request: web.Request) -> web.Response:
        if not self._controls(request):
            return self._refuse_viewer()
        cal, fit_id = self._shown_calibration(), self.fitter.shown.id if self.fitter.shown else None
        if cal is None:
            return _error(409, "no fit yet: nothing to send")
        sent, failed = await self._through_link(lambda rec: self.link.send(rec, cal))
        if failed is not None:
            return failed
        return web.json_response({**sent, "fit_id": fit_id, "calibration": cal.to_dict()})

    async def api_clear(self, request: web.Request) -> web.Response:
        if not self._controls(request):
            return self._refuse_viewer()
        _, failed = await self._through_link(self.link.clear)
        if failed is not None:
            return failed
        self.fitter.reset(self.samples.generation)
        self._figures_key = None
        return web.json_response({"n_samples": len(self.samples)})

    async def api_record_start(self, request: web.Request) -> web.Response:
        if not self._controls(request):
            return self._refuse_viewer()
        info, failed = await self._through_link(self.link.record_start)
        return failed or web.json_response({"recording": info})

    async def api_record_stop(self, request: web.Request) -> web.Response:
        if not self._controls(request):
            return self._refuse_viewer()
        info, failed = await self._through_link(self.link.record_stop)
        return failed or web.json_response({"recording": info})

    async def api_export(self, request: web.Request) -> web.StreamResponse:
        if not self._controls(request):
            return self._refuse_viewer()
        formats = exporting.formats()
        name = request.query.get("format", "")
        if name not in formats:
            return _error(400, f"unknown export format {name[:40]!r}", f"use one of: {', '.join(formats)}")
        cal = self._shown_calibration()
        if cal is None:
            return _error(409, "no fit yet: nothing to export")
        try:
            content, suffix = exporting.export(cal, name)
        except IroncalError as exc:
            message, hint = exc.render(flag_name)
            return _error(422, message, hint)
        filename = f"calibration-{name}{suffix}"
        return web.Response(
            body=content if isinstance(content, bytes) else content.encode("utf-8"),
            content_type="application/octet-stream",
            headers={"Content-Disposition": f'attachment; filename="{filename}"'},
        )

    async def download_calibration(self, request: web.Request) -> web.StreamResponse:
        if not self.saved or not Path(self.saved[-1]).is_file():
            return _error(404, "no calibration saved yet", "press Save calibration")
        return _attachment(Path(self.saved[-1]))

    async def download_recording(self, request: web.Request) -> web.StreamResponse:
        path = self.link.recording_path
        if path is None or not path.is_file():
            return _error(404, "no recording yet", "press Start recording")
        return _attachment(path)


def _attachment(path: Path) -> web.FileResponse:
    return web.FileResponse(path, headers={"Content-Disposition": f'attachment; filename="{path.name}"'})
