"""Low-pass filtering of magnetometer recordings, matched to the sample rate and the measured noise.

The filter is a Butterworth low-pass (``scipy.signal.butter``, second-order sections) run forwards
and backwards (``sosfiltfilt``): zero phase, so a filtered recording stays aligned in time with its
accelerometer and gyroscope, and the magnitude response is the square of the Butterworth's
(-6 dB at the cutoff). It assumes uniform sampling at the recording's mean rate.

For white noise of standard deviation ``s`` per sample, the filtered noise has standard deviation
``s * white_noise_gain`` with ``white_noise_gain**2 = mean over [0, Nyquist] of |H(f)|**4``.

:func:`auto_cutoff` picks the cutoff from a recording's own spectrum: the highest frequency where
the signal stands clearly above the white-noise floor, times a margin.
"""

from dataclasses import dataclass

import numpy as np

from ironcal.errors import InputError
from ironcal.recording import Recording

#: Butterworth order of the designed filter (applied twice by the zero-phase run).
DEFAULT_ORDER = 4
#: Highest cutoff accepted, as a fraction of the Nyquist frequency; above it a filter removes almost nothing.
MAX_CUTOFF_FRACTION = 0.8
#: auto_cutoff: the signal band ends where the summed PSD falls below this multiple of the noise floor.
SIGNAL_TO_NOISE_FLOOR = 10.0
#: auto_cutoff: the cutoff is this multiple of the signal band edge (the response is -6 dB at the cutoff).
CUTOFF_MARGIN = 2.0


@dataclass(frozen=True)
class LowPass:
    """A zero-phase Butterworth low-pass: ``cutoff_hz`` and ``rate_hz`` in Hz, ``order`` per pass."""

    cutoff_hz: float
    rate_hz: float
    order: int = DEFAULT_ORDER

    @property
    def sos(self) -> np.ndarray:
        """Second-order sections (order/2, 6) of one pass."""
        from scipy import signal

        return signal.butter(self.order, self.cutoff_hz, btype="low", fs=self.rate_hz, output="sos")

    @property
    def min_samples(self) -> int:
        """Fewest samples the zero-phase run accepts (the edge padding of ``sosfiltfilt``)."""
        return 3 * (2 * len(self.sos) + 1) + 1

    @property
    def white_noise_gain(self) -> float:
        """Ratio of output to input standard deviation for white noise (dimensionless, < 1)."""
        from scipy import signal

        _, h = signal.sosfreqz(self.sos, worN=8192)
        return float(np.sqrt(np.mean(np.abs(h) ** 4)))

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Filter ``x`` (N,) or (N, k) along time (axis 0), zero phase; same units and shape.

        The ends are padded by odd reflection over 8 periods of the cutoff (or as much of the
        recording as there is), long enough for the start-up transient to die out before the data
        begin, so a recording's first and last seconds keep their trend.
        """
        x = np.asarray(x, dtype=float)
        if len(x) < self.min_samples:
            raise ValueError(f"a zero-phase filter of order {self.order} needs at least {self.min_samples} samples")
        padlen = min(len(x) - 1, max(self.min_samples - 1, int(np.ceil(8 * self.rate_hz / self.cutoff_hz))))
        from scipy import signal

        return signal.sosfiltfilt(self.sos, x, axis=0, padlen=padlen)

    def to_dict(self) -> dict:
        """Description of the filter, JSON-ready."""
        return {
            "type": "butterworth low-pass, zero phase (forward-backward)",
            "order_per_pass": self.order,
            "cutoff_hz": self.cutoff_hz,
            "rate_hz": self.rate_hz,
            "white_noise_gain": self.white_noise_gain,
        }


def design_lowpass(cutoff_hz: float, rate_hz: float, order: int = DEFAULT_ORDER, where: str | None = None) -> LowPass:
    """A :class:`LowPass` for ``cutoff_hz`` at ``rate_hz``; :class:`InputError` when the cutoff cannot work."""
    nyquist = rate_hz / 2.0
    if not (np.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise InputError(
            f"the cutoff must be a positive frequency in Hz, not {cutoff_hz}", where=where, param="cutoff_hz"
        )
    if cutoff_hz > MAX_CUTOFF_FRACTION * nyquist:
        raise InputError(
            f"a cutoff of {cutoff_hz:g} Hz is above {MAX_CUTOFF_FRACTION:g} x the Nyquist frequency "
            f"({nyquist:g} Hz at {rate_hz:g} Hz sampling), so the filter would remove almost nothing",
            where=where,
            param="cutoff_hz",
            hint=f"choose a cutoff below {MAX_CUTOFF_FRACTION * nyquist:.3g} Hz",
        )
    return LowPass(cutoff_hz=float(cutoff_hz), rate_hz=float(rate_hz), order=order)


def recording_rate_hz(rec: Recording, rate_hz: float | None = None) -> float:
    """Sample rate of ``rec`` in Hz: ``rate_hz`` when given, else the mean rate of its time column.

    Raises :class:`InputError` when neither is available or the times do not increase.
    """
    if rate_hz is not None:
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise InputError(f"the sample rate must be a positive number of Hz, not {rate_hz}", param="rate_hz")
        return float(rate_hz)
    if rec.t is None:
        raise InputError(
            "the recording has no time column, so its sample rate is unknown",
            where=rec.source,
            hint="add a column t (seconds) or give the sample rate ({param:rate_hz})",
        )
    dt = np.diff(rec.t)
    bad = np.flatnonzero(~(dt > 0))
    if len(bad):
        k = int(bad[0]) + 1
        line = f":{rec.line_numbers[k]}" if rec.line_numbers is not None else ""
        raise InputError(
            f"time does not increase ({rec.t[k - 1]:g} s then {rec.t[k]:g} s)",
            where=f"{rec.source}{line}",
            hint="sort the rows by time, or give the sample rate ({param:rate_hz})",
        )
    if len(rec.t) < 2:
        raise InputError("one sample has no sample rate", where=rec.source)
    return float((len(rec.t) - 1) / (rec.t[-1] - rec.t[0]))


def timing_irregularity(t: np.ndarray | None) -> float:
    """Fraction (0..1) of sample intervals more than 50 % away from the median interval; 0 without times."""
    if t is None or len(t) < 3:
        return 0.0
    dt = np.diff(t)
    return float(np.mean(np.abs(dt - np.median(dt)) > 0.5 * np.median(dt)))


def white_noise_from_differences(x: np.ndarray) -> np.ndarray:
    """White-noise standard deviation per column of ``x`` (N, k), same units, despite smooth motion.

    Second differences x[k+1] - 2 x[k] + x[k-1] of white noise of std s have std s * sqrt(6) and
    cancel motion that is slow against the sample rate. Their RMS is taken over the central 98 %
    (so spikes do not count) and divided by 0.9346, the RMS of a Gaussian cut at its 1 % tails;
    unlike a median, this stays right for data quantised in steps as large as the noise.
    """
    d2 = np.diff(np.asarray(x, dtype=float), n=2, axis=0)
    d2 = d2 - np.median(d2, axis=0)
    lo, hi = np.percentile(d2, [1.0, 99.0], axis=0)
    central = np.where((d2 >= lo) & (d2 <= hi), d2, np.nan)
    return np.sqrt(np.nanmean(central**2, axis=0)) / 0.9346 / np.sqrt(6.0)


def auto_cutoff(
    x: np.ndarray, rate_hz: float, noise_std: np.ndarray | None = None, min_cutoff_hz: float = 0.0
) -> tuple[float | None, str]:
    """Choose a cutoff (Hz) for ``x`` (N, 3) sampled at ``rate_hz`` from its spectrum and noise.

    ``noise_std`` (3,) is the white noise per axis in the units of ``x`` (default: estimated from
    ``x`` by :func:`white_noise_from_differences`). The Welch PSD summed over the axes is compared
    with the white floor ``2 sum(s**2) / rate``; the signal band ends at the highest frequency where
    the PSD exceeds :data:`SIGNAL_TO_NOISE_FLOOR` times the floor, and the cutoff is
    :data:`CUTOFF_MARGIN` times that, at least ``min_cutoff_hz``. Returns ``(cutoff, reason)``;
    the cutoff is None when the signal fills the band and no low-pass would help.
    """
    x = np.asarray(x, dtype=float)
    s = white_noise_from_differences(x) if noise_std is None else np.asarray(noise_std, dtype=float)
    nyquist = rate_hz / 2.0
    floor = 2.0 * float(np.sum(s**2)) / rate_hz
    if floor <= 0:
        return None, "no noise is measurable (the samples are free of white noise), so there is nothing to filter"
    nperseg = int(min(len(x), 2 ** np.ceil(np.log2(max(16.0, 8.0 * rate_hz)))))
    from scipy import signal

    f, p = signal.welch(x, fs=rate_hz, nperseg=nperseg, axis=0, detrend="linear")
    above = np.flatnonzero(p.sum(axis=1) > SIGNAL_TO_NOISE_FLOOR * floor)
    edge = float(f[above[-1]]) if len(above) else float(f[1])
    cutoff = max(CUTOFF_MARGIN * edge, min_cutoff_hz, float(f[1]))
    cutoff = float(f"{cutoff:.2g}")
    reason = (
        f"the signal stands {SIGNAL_TO_NOISE_FLOOR:g}x above the noise floor up to {edge:.3g} Hz; "
        f"cutoff = {CUTOFF_MARGIN:g} x that"
    )
    if cutoff > MAX_CUTOFF_FRACTION * nyquist:
        return None, (
            f"the signal stands above the noise up to {edge:.3g} Hz, close to the Nyquist frequency "
            f"({nyquist:.3g} Hz): a low-pass would remove signal; sample faster to filter"
        )
    return cutoff, reason


def recording_cutoff(
    rec: Recording, rate_hz: float, still: Recording | None = None, still_rate_hz: float | None = None
) -> tuple[float, str]:
    """The cutoff (Hz) :func:`auto_cutoff` chooses for ``rec`` sampled at ``rate_hz``, with the white noise
    measured on ``still`` (the same sensor held still, at ``still_rate_hz``; its bias-instability time
    bounds the cutoff from below) or estimated from ``rec`` itself; and the reason, in words.
    Raises :class:`InputError` when no low-pass would help, or ``rec`` holds extreme samples."""
    from ironcal.fit.extreme import refuse_extreme
    from ironcal.noise import static_noise

    refuse_extreme(rec.mag, rec.mag_units, "the noise estimate needs every sample", rec.source, rec.line_numbers)
    noise_std: np.ndarray | None = None
    min_cutoff, source = 0.0, "estimated from the recording's second differences"
    if still is not None:
        if still.mag_units != rec.mag_units:
            raise InputError(
                f"the still recording is in {still.mag_units}, the recording in {rec.mag_units}",
                where=still.source,
                hint="use recordings in the same units ({param:mag_units})",
            )
        noise = static_noise(
            still.mag, still_rate_hz or rate_hz, still.mag_units, where=still.source, line_numbers=still.line_numbers
        )
        noise_std = np.array([a.white_std for a in noise.axes])
        min_cutoff = max((0.443 / a.bias_tau_s for a in noise.axes if a.bias_resolved), default=0.0)
        source = f"measured on {still.source}"
    cutoff, reason = auto_cutoff(rec.mag, rate_hz, noise_std, min_cutoff)
    if cutoff is None:
        raise InputError(
            f"no useful low-pass for this recording: {reason}",
            where=rec.source,
            hint="keep the recording as it is, or give the cutoff ({param:cutoff_hz}) to filter anyway",
        )
    return cutoff, f"{reason} (white noise {source})"


def filter_recording(rec: Recording, lowpass: LowPass) -> Recording:
    """A copy of ``rec`` whose magnetometer columns are filtered (same units); other columns unchanged.
    Extreme samples are refused (:func:`~ironcal.fit.extreme.refuse_extreme`): the filter would spread them."""
    from ironcal.fit.extreme import refuse_extreme

    refuse_extreme(
        rec.mag, rec.mag_units, "a filter would spread them over their neighbours", rec.source, rec.line_numbers
    )
    return Recording(
        mag=lowpass.apply(rec.mag),
        mag_units=rec.mag_units,
        t=rec.t,
        accel=rec.accel,
        accel_units=rec.accel_units,
        gyro=rec.gyro,
        gyro_units=rec.gyro_units,
        temp=rec.temp,
        overflow=rec.overflow,
        source=rec.source,
        line_numbers=rec.line_numbers,
    )
