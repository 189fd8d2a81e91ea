"""A virtual ironcal device served from a background thread on a new pseudo-terminal, for tests."""

import os
import threading
import time

from ironcal.board_sim.device import DeviceState
from ironcal.board_sim.virtual import TX_BUFFER_BYTES, Faults, SimulatedSource, VirtualDevice, open_pty


class PacedClock:
    """The clock of a sped-up virtual board: ``speed`` times real time while its host keeps up, real time while
    the host lags (more than a real board's transmit buffer waits to be sent).

    A board and its host in one test process share one interpreter: at ten times the real rate (1000 lines a
    second) a loaded machine cannot encode and decode the lines as fast as they are due (about 0.3 ms of CPU a
    line), so a board whose clock runs on regardless builds a backlog of seconds that no real board can hold,
    and an answer to the host waits behind it (``no answer to $ICHELLO within 2 s``). A real board's answer
    waits behind at most its 8 KB buffer, 0.7 s at 115 200 baud, well within the host's 2 s.
    """

    def __init__(self, speed: float):
        self.speed = speed
        self.device: VirtualDevice | None = None
        self._real = time.monotonic()
        self._now = self._real * speed

    def __call__(self) -> float:
        real = time.monotonic()
        lagging = self.device is not None and self.device._tx_bytes > TX_BUFFER_BYTES
        self._now += (real - self._real) * (1.0 if lagging else self.speed)
        self._real = real
        return self._now


class DeviceThread:
    """A virtual device served from a background thread on a new pty."""

    def __init__(self, faults=Faults(), samples=None, seed=3, imu=True, stopped=True, motion=None, speed=1.0, **kw):
        self.source = SimulatedSource("realistic", seed, imu=imu, motion=motion)
        state = DeviceState(identity=self.source.identity, streaming=not stopped)
        clock = None
        if speed != 1.0:  # the device's clock runs `speed` times faster: more samples per second of test
            kw["clock"] = clock = PacedClock(speed)
            # and it keeps every line however far behind a host starved on a busy machine falls (a test at
            # this speed counts on every line; at 1000 lines/s a real 8 KB buffer holds 0.1 s) ...
            kw.setdefault("tx_buffer_bytes", 2**40)
            # ... so its link must drain them as fast as the host reads: at the real baud rate an answer
            # would wait behind the whole backlog, which a real board's 8 KB buffer bounds at 0.7 s
            kw.setdefault("baud", 1000 * 115200)
        self.device = VirtualDevice(self.source, state, faults, max_samples=samples, **kw)
        if clock is not None:
            clock.device = self.device
        self.master, self.slave, self.path = open_pty()
        self.thread = threading.Thread(target=self.device.run, args=(self.master,), daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.device.stop_requested = True
        self.thread.join(5)
        os.close(self.master)
        os.close(self.slave)
