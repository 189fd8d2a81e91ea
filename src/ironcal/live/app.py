"""``ironcal live`` put together: the port (or the simulated board), the session, the fitter and the server.

:func:`serve` binds the page to the loopback addresses (127.0.0.1 and ::1) unless a host is given, prints
its URL with the token, opens the browser, and runs until Ctrl-C; then it closes the recording, stops the
fit and releases the port.
"""

import asyncio
import contextlib
import os
import socket
import sys
import threading
import webbrowser
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from aiohttp import web

from ironcal.errors import InputError
from ironcal.live.fitter import Fitter
from ironcal.live.link import SerialLink
from ironcal.live.samples import Samples
from ironcal.live.server import LiveServer
from ironcal.serial.acquire import STOP_SIGNALS, open_port
from ironcal.serial.formats import PlainSpec

if TYPE_CHECKING:
    from ironcal.pipeline import FitOptions

LOOPBACK = ("127.0.0.1", "::1")
WILDCARDS = ("0.0.0.0", "::", "")


@dataclass(frozen=True)
class LiveOptions:
    """What ``ironcal live`` was asked: the port (or ``sim``), its line format, the fit's options, where the
    page is served (``host`` None: the loopback addresses; ``http_port`` 0: any free port) and the folder
    the server writes into."""

    port: str | None
    sim: bool
    baud: int
    fmt: str
    plain: PlainSpec | None
    fit: "FitOptions"
    http_port: int
    host: str | None
    output_dir: Path
    open_browser: bool
    token: str | None = None


class SimulatedBoard:
    """``--sim``: the simulated MPU-9250 board of ``ironcal device-sim`` on a pseudo-terminal, in a thread."""

    def __init__(self, seed: int = 0):
        from ironcal.board_sim.device import DeviceState
        from ironcal.board_sim.virtual import SimulatedSource, VirtualDevice, open_pty

        source = SimulatedSource("realistic", seed)
        self.device = VirtualDevice(source, DeviceState(identity=source.identity))
        self.master, self.slave, self.path = open_pty()
        self._thread = threading.Thread(target=self.device.run, args=(self.master,), name="ironcal-sim", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self.device.stop_requested = True
        self._thread.join(5)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)


def check_output_dir(folder: Path) -> Path:
    """The output folder, created when its parent exists; refused when it cannot be written."""
    if folder.exists() and not folder.is_dir():
        raise InputError("is not a folder", where=str(folder), hint="give a folder for the files the page saves")
    if not folder.exists():
        if not folder.parent.is_dir():
            raise InputError("the output folder's parent does not exist", where=str(folder))
        folder.mkdir()
    if not os.access(folder, os.W_OK):
        raise InputError("the output folder is not writable", where=str(folder))
    return folder


def allowed_names(host: str | None) -> list[str]:
    """The names a browser may use for the server (its ``Host`` header): the loopback names, the given
    host, and for a wildcard address the machine's own names and addresses."""
    names = ["127.0.0.1", "localhost", "::1"]
    if host is None:
        return names
    if host not in WILDCARDS:
        return [host]
    hostname = socket.gethostname()
    names += [hostname, socket.getfqdn()]
    with contextlib.suppress(OSError):
        names += [str(info[4][0]) for info in socket.getaddrinfo(hostname, None)]  # typed str | int
    return names


def has_display() -> bool:
    """Whether a graphical browser can be opened (without one, Python's webbrowser would start a text browser
    in this terminal)."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


async def _bind(runner: web.AppRunner, hosts: list[str], port: int, say) -> int:
    """Serve on every host that can be bound, all on the same port; the port."""
    bound = 0
    for host in hosts:
        try:
            site = web.TCPSite(runner, host, port, reuse_address=True)
            await site.start()
        except OSError as exc:
            if bound or host != hosts[0]:
                say(f"not serving on {host}: {exc.strerror}")
                continue
            raise InputError(f"cannot serve on {host}:{port}: {exc.strerror}", where="--http-port") from None
        bound += 1
        port = port or runner.addresses[-1][1]
    return port


async def _serve(opts: LiveOptions, out: TextIO) -> dict:
    def say(text: str) -> None:
        print(f"ironcal live: {text}", file=out, flush=True)

    board = None
    port_obj = None
    if opts.sim:
        board = SimulatedBoard()
        board.start()
        path = board.path
        say(f"simulated board on {path}")
    else:
        assert opts.port is not None  # serve() refuses neither --port nor --sim
        path = opts.port
        if Path(path).exists():
            port_obj = open_port(path, opts.baud)
    samples = Samples()
    link = SerialLink(path, opts.baud, opts.fmt, opts.plain, samples, opts.output_dir, port=port_obj, on_event=say)
    fitter = Fitter(opts.fit)
    server = LiveServer(link, samples, fitter, opts.output_dir, token=opts.token, on_event=say)
    runner = web.AppRunner(server.app(), access_log=None, handle_signals=False)
    await runner.setup()
    try:
        hosts = list(LOOPBACK) if opts.host is None else [opts.host]
        http_port = await _bind(runner, hosts, opts.http_port, say)
        for name in allowed_names(opts.host):
            server.allow(name, http_port)
        shown = "127.0.0.1" if opts.host is None or opts.host in WILDCARDS else opts.host
        shown = f"[{shown}]" if ":" in shown else shown
        url = f"http://{shown}:{http_port}/?token={server.token}"
        if opts.host is not None:
            say(
                f"warning: serving on {opts.host}, not only this computer: anyone who can reach it and has the "
                "URL's token can control the port and write files in the output folder"
            )
        fitter.start()
        link.start()
        say(f"open {url}  (Ctrl-C to stop; files go to {opts.output_dir})")
        if opts.open_browser and has_display():
            threading.Thread(target=webbrowser.open, args=(url,), daemon=True).start()
        elif opts.open_browser:
            say("no graphical display here: open the URL above in a browser on this computer")
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in STOP_SIGNALS:
            loop.add_signal_handler(sig, stop.set)
        try:
            await stop.wait()
        finally:
            for sig in STOP_SIGNALS:
                loop.remove_signal_handler(sig)
    finally:
        link.stop()
        fitter.close()
        await runner.cleanup()
        if board is not None:
            board.stop()
    return {"samples": len(samples), "recording": link.recording_path, "saved": server.saved}


def serve(opts: LiveOptions, out: TextIO) -> dict:
    """Run the live page until Ctrl-C; what was received and written."""
    if not opts.sim and not opts.port:
        raise InputError("give the serial port (--port DEV) or --sim", hint="ironcal live --sim needs no hardware")
    check_output_dir(opts.output_dir)
    return asyncio.run(_serve(opts, out))
