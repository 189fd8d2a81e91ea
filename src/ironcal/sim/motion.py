"""Motions of the sensor: attitudes over time and the angular rate and linear acceleration behind them.

An attitude R maps body (sensor) vectors to north-east-down: ``v_ned = R @ v_body``.

* ``sphere``: still poses, uniform on SO(3) (normalised 4-D Gaussian quaternions).
* ``tilt``: still poses, heading uniform in [0, 360) deg, pitch and roll each uniform in
  [-tilt, +tilt] deg (R = Rz(yaw) Ry(pitch) Rx(roll)).
* ``planar``: still poses, one body axis pointing down, heading uniform.
* ``hand``: a continuous path. The body angular rate is low-pass filtered white noise (second-order
  Butterworth, ``bandwidth_hz``), scaled to an RMS of half ``max_rate_dps`` and softly bounded by
  ``max_rate_dps`` (|w| -> max tanh(|w| / max)); it is held constant over each sample interval, so
  R[k+1] = R[k] exp(w[k] dt) exactly. A random walk on SO(3), it covers the sphere given time.
  Optional linear acceleration (NED, RMS ``linear_accel_g`` per axis) is filtered noise of the
  same bandwidth; it has no position model behind it.
* ``static``: one attitude (uniform on SO(3)) held for every sample, for noise analysis.
* ``flight``: a multirotor flight of N / rate seconds (:func:`flight_profile`): on the ground, take-off,
  then hovers, straight legs (pitched forward), banked turns, a climb and a descent in random order,
  landing; roll and pitch within ±``tilt_deg``, yaw turns through every heading; the throttle (0–1)
  that flies it. The linear acceleration is left at zero (attitude and throttle are what the
  magnetometer sees).

For the still-pose motions the angular rate and the linear acceleration are zero: each sample is a
separate pose held still, as when a sensor is set down in turn on many faces.
"""

from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import butter, lfilter
from scipy.spatial.transform import Rotation

from ironcal.sim.constants import MOTION_KINDS

#: Rotation taking the named body axis onto NED down, for planar motion.
_AXIS_DOWN = {
    "z": ("x", 0.0),
    "-z": ("x", 180.0),
    "x": ("y", -90.0),
    "-x": ("y", 90.0),
    "y": ("x", 90.0),
    "-y": ("x", -90.0),
}


@dataclass(frozen=True)
class Motion:
    """What motion to make; each option applies to the kinds named in its comment."""

    kind: str = "sphere"
    tilt_deg: float = 30.0  # tilt: the largest |roll| and |pitch|, 0..90 deg
    vertical_axis: str = "z"  # planar: the body axis pointing down: x, y, z, -x, -y or -z
    max_rate_dps: float = 180.0  # hand: bound on the angular rate magnitude, deg/s
    bandwidth_hz: float = 0.5  # hand: bandwidth of the angular rate (and linear acceleration)
    linear_accel_g: float = 0.0  # hand: RMS linear acceleration per NED axis, g

    def __post_init__(self):
        if self.kind not in MOTION_KINDS:
            raise ValueError(f"motion must be one of {', '.join(MOTION_KINDS)}, not {self.kind!r}")
        if not 0.0 <= self.tilt_deg <= 90.0:
            raise ValueError(f"tilt must be between 0 and 90 degrees, not {self.tilt_deg}")
        if self.vertical_axis not in _AXIS_DOWN:
            raise ValueError(f"vertical axis must be one of {', '.join(_AXIS_DOWN)}, not {self.vertical_axis!r}")
        if not self.max_rate_dps > 0 or not self.bandwidth_hz > 0 or not self.linear_accel_g >= 0:
            raise ValueError("hand motion needs max rate > 0, bandwidth > 0 and linear acceleration >= 0")

    def to_dict(self) -> dict:
        """The options that matter for this kind, JSON-ready."""
        keep = {
            "sphere": (),
            "static": (),
            "tilt": ("tilt_deg",),
            "planar": ("vertical_axis",),
            "hand": ("max_rate_dps", "bandwidth_hz", "linear_accel_g"),
            "flight": ("tilt_deg",),
        }[self.kind]
        return {"kind": self.kind, **{k: v for k, v in asdict(self).items() if k in keep}}


@dataclass(frozen=True, eq=False)
class Trajectory:
    """``t`` (N,) s; ``attitude`` N rotations body -> NED; ``rate_body_dps`` (N, 3) true angular rate
    in the body frame (held over [t[k], t[k+1])); ``accel_ned_g`` (N, 3) linear acceleration in g;
    ``throttle`` (N,) 0–1 for a flight, else None."""

    t: np.ndarray
    attitude: Rotation
    rate_body_dps: np.ndarray
    accel_ned_g: np.ndarray
    throttle: np.ndarray | None = None

    def specific_force_g(self) -> np.ndarray:
        """What an ideal accelerometer reads (N, 3) in g, body frame: R^T (a - g), g = [0, 0, 1] g."""
        return self.attitude.inv().apply(self.accel_ned_g - np.array([0.0, 0.0, 1.0]))

    def field_body(self, field_ned) -> np.ndarray:
        """A constant NED vector (3,) seen in the body frame at each sample (N, 3): R^T v."""
        return self.attitude.inv().apply(np.asarray(field_ned, dtype=float))


def uniform_rotations(n: int, rng: np.random.Generator) -> Rotation:
    """n rotations uniform on SO(3) (Haar measure)."""
    q = rng.standard_normal((n, 4))
    return Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True))


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p * q (the order of rotation composition) of scalar-last quaternions stored
    component first, (4, ...), so that each component is contiguous."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    out = np.empty((4, *np.broadcast_shapes(p.shape[1:], q.shape[1:])))
    out[0] = pw * qx + px * qw + py * qz - pz * qy
    out[1] = pw * qy - px * qz + py * qw + pz * qx
    out[2] = pw * qz + px * qy - py * qx + pz * qw
    out[3] = pw * qw - px * qx - py * qy - pz * qz
    return out


def _zyx_quat(yaw_deg, pitch_deg, roll_deg) -> np.ndarray:
    """Scalar-last quaternions (N, 4) of Rz(yaw) Ry(pitch) Rx(roll), angles (N,) in degrees."""
    y, p, r = (np.radians(np.asarray(a, dtype=float)) / 2 for a in (yaw_deg, pitch_deg, roll_deg))
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    return np.column_stack(
        [
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
            cy * cp * cr + sy * sp * sr,
        ]
    )


def _scan(p: np.ndarray) -> np.ndarray:
    """In place along the last axis of (4, ..., L): p[..., k] becomes p[..., 0] ... p[..., k]."""
    step = 1
    while step < p.shape[-1]:
        p[..., step:] = _quat_mul(p[..., :-step], p[..., step:])  # Hillis-Steele: log2(L) passes
        step *= 2
    return p


def _prefix_products(q: np.ndarray, block: int = 256) -> np.ndarray:
    """Running products q[0] q[1] ... q[k] (N, 4) for every k, vectorised: scan within blocks of
    ``block`` samples, then across the block totals, then carry each total into the next block."""
    n = len(q)
    p = np.zeros((4, -(-n // block) * block))
    p[3] = 1.0  # padded with identities
    p[:, :n] = q.T
    p = _scan(p.reshape(4, -1, block))
    carry = _scan(p[:, :-1, -1].copy())  # products of all the samples before blocks 1, 2, ...
    p[:, 1:] = _quat_mul(carry[:, :, None], p[:, 1:])
    p = p.reshape(4, -1)[:, :n]
    return np.ascontiguousarray((p / np.linalg.norm(p, axis=0)).T)


class _SmoothNoise:
    """Low-pass filtered white noise (3 axes, unit std), continuing from one call to the next."""

    def __init__(self, rate_hz: float, bandwidth_hz: float, rng: np.random.Generator):
        if bandwidth_hz >= rate_hz / 2:
            raise ValueError(f"hand-motion bandwidth {bandwidth_hz} Hz must be below half the rate {rate_hz} Hz")
        self._b, self._a = butter(2, bandwidth_hz / (rate_hz / 2))
        self._rng = rng
        settle = int(np.ceil(10 * rate_hz / bandwidth_hz))  # start-up transient, discarded
        impulse = lfilter(self._b, self._a, np.r_[1.0, np.zeros(settle)])
        self._gain = 1.0 / np.sqrt(np.sum(impulse**2))
        _, self._state = lfilter(self._b, self._a, rng.standard_normal((settle, 3)), axis=0, zi=np.zeros((2, 3)))

    def take(self, n: int) -> np.ndarray:
        """The next (n, 3) values."""
        out, self._state = lfilter(self._b, self._a, self._rng.standard_normal((n, 3)), axis=0, zi=self._state)
        return out * self._gain


class MotionGenerator:
    """Samples of ``motion`` at ``rate_hz`` drawn from ``rng``; each :meth:`take` continues the last.

    Still poses are independent from sample to sample; the hand path carries on from its last
    attitude and rate, so blocks joined end to end form one smooth path.
    """

    def __init__(self, motion: Motion, rate_hz: float, rng: np.random.Generator):
        if not rate_hz > 0:
            raise ValueError(f"rate must be positive, not {rate_hz}")
        self.motion, self.rate_hz, self._rng = motion, float(rate_hz), rng
        self._next_index = 0
        self._attitude = uniform_rotations(1, rng) if motion.kind in ("hand", "static") else None
        if motion.kind == "hand":
            self._rate = _SmoothNoise(rate_hz, motion.bandwidth_hz, rng)
            self._accel = _SmoothNoise(rate_hz, motion.bandwidth_hz, rng) if motion.linear_accel_g > 0 else None

    def take(self, n_samples: int) -> Trajectory:
        """The next ``n_samples`` samples, at t = k / rate_hz s for the running sample number k."""
        if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
            raise ValueError(f"need at least 1 sample (an integer), not {n_samples!r}")
        n, m = int(n_samples), self.motion
        t = (self._next_index + np.arange(n)) / self.rate_hz
        self._next_index += n
        still = np.zeros((n, 3))
        if m.kind == "hand":
            return Trajectory(t, *self._hand(n))
        if m.kind == "flight":
            attitude, throttle = flight_profile(n, self.rate_hz, self._rng, m.tilt_deg)
            rate = _body_rate_dps(attitude, self.rate_hz)
            return Trajectory(t, attitude, rate, still.copy(), throttle)
        if m.kind == "static":
            assert self._attitude is not None  # set in __init__ for static motion
            attitude = Rotation.from_quat(np.tile(self._attitude.as_quat(), (n, 1)))
        elif m.kind == "sphere":
            attitude = uniform_rotations(n, self._rng)
        elif m.kind == "tilt":
            yaw = self._rng.uniform(0.0, 360.0, n)
            pitch, roll = self._rng.uniform(-m.tilt_deg, m.tilt_deg, (2, n))
            attitude = Rotation.from_quat(_zyx_quat(yaw, pitch, roll))
        else:  # planar
            axis, angle = _AXIS_DOWN[m.vertical_axis]
            heading = _zyx_quat(self._rng.uniform(0.0, 360.0, n), np.zeros(n), np.zeros(n))
            level = Rotation.from_euler(axis, angle, degrees=True).as_quat()
            attitude = Rotation.from_quat(_quat_mul(heading.T, level[:, None]).T)
        return Trajectory(t, attitude, still, still.copy())

    def _hand(self, n: int) -> tuple[Rotation, np.ndarray, np.ndarray]:
        top = self.motion.max_rate_dps
        rate = self._rate.take(n) * (0.5 * top / np.sqrt(3))
        norm = np.linalg.norm(rate, axis=1, keepdims=True)
        rate = np.divide(rate * top * np.tanh(norm / top), norm, out=np.zeros_like(rate), where=norm > 0)
        steps = Rotation.from_rotvec(np.radians(rate) / self.rate_hz).as_quat()  # body frame, R[k]^T R[k+1]
        first = self._attitude
        assert first is not None  # set in __init__ for hand motion
        path = Rotation.from_quat(_quat_mul(first.as_quat().T, _prefix_products(steps).T).T)  # R[k+1], k < n
        self._attitude = path[-1:]
        attitude = Rotation.concatenate([first, path[:-1]]) if n > 1 else first
        accel = self._accel.take(n) * self.motion.linear_accel_g if self._accel else np.zeros((n, 3))
        return attitude, rate, accel


def trajectory(motion: Motion, n_samples: int, rate_hz: float, rng: np.random.Generator) -> Trajectory:
    """Make ``n_samples`` samples of ``motion`` at ``rate_hz`` (samples at t = k / rate_hz, s)."""
    return MotionGenerator(motion, rate_hz, rng).take(n_samples)


#: Phases of a flight after take-off: (name, throttle, pitch as a fraction of the largest tilt, yaw rate deg/s,
#: bank as a fraction of the largest tilt), each held for a random 8-25 s.
_FLIGHT_PHASES = {
    "hover": (0.50, 0.0, 0.0, 0.0),
    "leg": (0.65, -0.8, 0.0, 0.0),
    "fast_leg": (0.75, -1.0, 0.0, 0.0),
    "turn_left": (0.60, -0.4, -30.0, -0.8),
    "turn_right": (0.60, -0.4, 30.0, 0.8),
    "yaw_spin": (0.50, 0.0, 45.0, 0.0),
    "climb": (0.85, 0.0, 0.0, 0.0),
    "descent": (0.35, 0.0, 0.0, 0.0),
    "brake": (0.55, 0.7, 0.0, 0.0),
}


def flight_profile(n: int, rate_hz: float, rng: np.random.Generator, tilt_deg: float = 25.0):
    """Attitudes (N rotations, body to NED) and throttle (N,) 0–1 of a multirotor flight of n samples.

    The phases (8 % on the ground, a take-off at throttle 0.8, then those of :data:`_FLIGHT_PHASES`,
    a landing) set targets for throttle, pitch, bank and yaw rate, smoothed by a 0.4 Hz low-pass
    (second order, forwards and backwards) plus 1° of turbulence; roll and pitch are clipped to
    ±``tilt_deg``. R = Rz(yaw) Ry(pitch) Rx(roll).
    """
    from scipy.signal import filtfilt

    duration = n / rate_hz
    target = np.zeros((n, 4))  # throttle, pitch, yaw rate, roll
    edges = [0.0, 0.08 * duration, 0.12 * duration]
    t = 0.12 * duration
    names = list(_FLIGHT_PHASES)
    plan = [("ground", (0.0, 0.0, 0.0, 0.0)), ("takeoff", (0.8, 0.0, 0.0, 0.0))]
    while t < 0.9 * duration:
        name = names[rng.integers(len(names))]
        thr, pitch, yaw_rate, bank = _FLIGHT_PHASES[name]
        plan.append((name, (thr, pitch * tilt_deg, yaw_rate * rng.uniform(0.5, 1.5), bank * tilt_deg)))
        t += rng.uniform(8.0, 25.0)
        edges.append(min(t, 0.9 * duration))
    plan += [("landing", (0.3, 0.0, 0.0, 0.0)), ("ground", (0.0, 0.0, 0.0, 0.0))]
    edges += [0.96 * duration, duration]
    times = np.arange(n) / rate_hz
    for (_, values), start, end in zip(plan, edges[:-1], edges[1:]):
        target[(times >= start) & (times < end)] = values
    b, a = butter(2, min(0.4 / (rate_hz / 2), 0.9))
    smooth = filtfilt(b, a, target, axis=0) if n > 30 else target
    turbulence = lfilter(*butter(2, min(1.0 / (rate_hz / 2), 0.9)), rng.standard_normal((n, 2)), axis=0)
    turbulence *= 1.0 / max(np.std(turbulence), 1e-12)
    airborne = smooth[:, 0] > 0.2
    pitch = np.clip(smooth[:, 1] + airborne * turbulence[:, 0], -tilt_deg, tilt_deg)
    roll = np.clip(smooth[:, 3] + airborne * turbulence[:, 1], -tilt_deg, tilt_deg)
    yaw = rng.uniform(0.0, 360.0) + np.cumsum(smooth[:, 2]) / rate_hz
    throttle = np.clip(smooth[:, 0] + 0.02 * airborne * turbulence[:, 0], 0.0, 1.0)
    return Rotation.from_quat(_zyx_quat(yaw, pitch, roll)), throttle


def _body_rate_dps(attitude: Rotation, rate_hz: float) -> np.ndarray:
    """Body angular rate (N, 3) deg/s from consecutive attitudes (the last one repeated)."""
    if len(attitude) < 2:
        return np.zeros((len(attitude), 3))
    step = (attitude[:-1].inv() * attitude[1:]).as_rotvec() * rate_hz
    return np.degrees(np.vstack([step, step[-1:]]))
