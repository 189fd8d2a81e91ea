"""The paper's static and dynamic analysis: sensor noise at rest, and what a calibration changes.

Static analysis (a recording of the sensor held still): per-axis mean and standard deviation in the
recording's units and in LSB (one quantisation step, given or read off the data), and the overlapping
Allan deviation (allantools ``oadev``) with the two figures read off it (IEEE Std 952 conventions):

* white-noise density ``N``: the -1/2 slope line sigma(tau) = N / sqrt(tau), in units/sqrt(Hz);
  the white noise per sample is ``N * sqrt(rate)``;
* bias instability ``B = sigma_min / 0.664`` at the flicker floor, in units, and the tau of that
  minimum: the first minimum of the curve after which it rises by more than twice the combined
  error bars, sigma / sqrt(2 (K - 1)) with K = N / m independent averages of m samples
  (conservative for the overlapping estimator), before falling below it again. Without such a
  rise the recording is too short to reach the floor: B is taken at the lowest point of the curve
  and is an upper bound (not resolved).

Dynamic analysis (a recording in motion, before and after a calibration): the spread of |B|, and
with an accelerometer the dip angle and the tilt-compensated magnetic heading (:mod:`ironcal.heading`;
magnetometer and accelerometer in the same axes).
"""

from dataclasses import dataclass
from typing import Any

import numpy as np

from ironcal import frames
from ironcal.calibration import norm_stats
from ironcal.errors import InputError
from ironcal.filtering import design_lowpass, white_noise_from_differences
from ironcal.heading import Tilt, angle_difference_deg
from ironcal.units import MAG_UNITS_UT

AXES = ("x", "y", "z")
#: IEEE Std 952: the flicker floor of the Allan deviation is 0.664 (sqrt(2 ln 2 / pi)) x the bias instability.
FLICKER_FLOOR_FACTOR = 0.664
#: A quantisation step is accepted when every value lies within this fraction of a step of the grid.
STEP_TOLERANCE = 0.05
#: A still recording's per-axis std is close to its white noise (second differences); beyond this
#: ratio on any axis the sensor moved or drifted during the recording.
STILL_RATIO_MAX = 3.0
#: Motion bandwidth assumed for a recommended filter when none is given, Hz (hand-held rotation).
DEFAULT_MOTION_BANDWIDTH_HZ = 5.0


def quantisation_step(x: np.ndarray) -> float | None:
    """The quantisation step of samples ``x`` (N,), in their units, or None when they are not on a grid.

    The candidate is the smallest gap between distinct values; it is accepted when every value is
    an integer number of candidates from the smallest value (within :data:`STEP_TOLERANCE`), then
    refined by least squares over the grid.
    """
    u = np.unique(np.asarray(x, dtype=float))
    if len(u) < 2:
        return None
    gaps = np.diff(u)
    gaps = gaps[gaps > 1e-9 * max(1.0, float(np.abs(u).max()))]
    if not len(gaps):
        return None
    k = (u - u[0]) / gaps.min()
    if np.max(np.abs(k - np.rint(k))) > STEP_TOLERANCE:
        return None
    k = np.rint(k)
    return float(np.sum(k * (u - u[0])) / np.sum(k * k))


@dataclass(frozen=True)
class AxisNoise:
    """Noise of one axis at rest; every value in the recording's units unless named otherwise.

    ``std_lsb`` is std / step (None without a step); ``white_density`` units/sqrt(Hz);
    ``white_std`` units per sample, from the Allan deviation; ``bias_instability`` units at
    ``bias_tau_s`` seconds, ``bias_resolved`` False when the Allan deviation did not clearly turn up;
    ``taus_s`` and ``adev`` the Allan deviation curve (s, units).
    """

    axis: str
    mean: float
    std: float
    std_lsb: float | None
    white_density: float
    white_std: float
    bias_instability: float
    bias_tau_s: float
    bias_resolved: bool
    taus_s: np.ndarray
    adev: np.ndarray


@dataclass(frozen=True)
class StaticNoise:
    """Static analysis of one still recording: ``axes`` (3 :class:`AxisNoise`), ``units``, ``rate_hz``,
    ``step`` (3,) quantisation step per axis or None, ``norm`` |B| statistics (see ``norm_stats``),
    ``spread_ratio`` (3,) std / white noise from second differences per axis: about 1 when still."""

    units: str
    rate_hz: float
    n_samples: int
    step: tuple | None
    step_source: str
    axes: tuple
    norm: dict
    spread_ratio: tuple

    @property
    def still(self) -> bool:
        """Whether the samples look still: every axis's std within STILL_RATIO_MAX x its white noise."""
        return all(r <= STILL_RATIO_MAX for r in self.spread_ratio)

    @property
    def ut_per_unit(self) -> float | None:
        """Size of one of ``units`` in uT (None for counts)."""
        return MAG_UNITS_UT.get(self.units)

    def to_dict(self) -> dict:
        """JSON-ready summary (the Allan curves included); ``std_uT`` is the std in uT (None for counts)."""
        ut = self.ut_per_unit
        return {
            "units": self.units,
            "rate_hz": self.rate_hz,
            "n_samples": self.n_samples,
            "duration_s": self.n_samples / self.rate_hz,
            "step": None if self.step is None else list(self.step),
            "step_source": self.step_source,
            "norm": self.norm,
            "spread_to_white_ratio": list(self.spread_ratio),
            "still": self.still,
            "axes": {
                a.axis: {
                    "mean": a.mean,
                    "std": a.std,
                    "std_uT": None if ut is None else a.std * ut,
                    "std_lsb": a.std_lsb,
                    "white_noise_density_per_sqrt_hz": a.white_density,
                    "white_noise_std": a.white_std,
                    "bias_instability": a.bias_instability,
                    "bias_instability_tau_s": a.bias_tau_s,
                    "bias_instability_resolved": a.bias_resolved,
                    "allan": {"tau_s": a.taus_s.tolist(), "adev": a.adev.tolist()},
                }
                for a in self.axes
            },
        }


def white_density_from_adev(taus: np.ndarray, adev: np.ndarray) -> float:
    """White-noise density N (units/sqrt(Hz)) from the leading -1/2-slope part of an Allan curve.

    Uses the points from the shortest tau up to the first whose local log-log slope rises above
    -0.3 (at least the first two), and averages log(sigma * sqrt(tau)) over them weighted by 1/tau,
    the number of independent averages each point rests on.
    """
    slopes = np.diff(np.log(adev)) / np.diff(np.log(taus))
    stop = np.flatnonzero(slopes > -0.3)
    n = max(2, int(stop[0]) + 1 if len(stop) else len(taus))
    return float(np.exp(np.average(np.log(adev[:n] * np.sqrt(taus[:n])), weights=1.0 / taus[:n])))


def _axis_noise(axis: str, x: np.ndarray, rate_hz: float, step: float | None) -> AxisNoise:
    import allantools

    taus, adev, _, _ = allantools.oadev(x - x.mean(), rate=rate_hz, data_type="freq", taus="octave")
    keep = adev > 0
    taus, adev = np.asarray(taus)[keep], np.asarray(adev)[keep]
    clusters = np.floor(len(x) / np.rint(taus * rate_hz))  # independent averages of length tau
    err = adev / np.sqrt(np.maximum(2.0 * (clusters - 1.0), 1.0))
    if len(taus) < 2:
        raise ValueError("the Allan deviation has fewer than two nonzero points")
    density = white_density_from_adev(taus, adev)
    k, resolved = bias_point(adev, err)
    std = float(x.std())
    return AxisNoise(
        axis=axis,
        mean=float(x.mean()),
        std=std,
        std_lsb=None if step is None else std / step,
        white_density=density,
        white_std=density * float(np.sqrt(rate_hz)),
        bias_instability=float(adev[k]) / FLICKER_FLOOR_FACTOR,
        bias_tau_s=float(taus[k]),
        bias_resolved=resolved,
        taus_s=taus,
        adev=adev,
    )


def bias_point(adev: np.ndarray, err: np.ndarray) -> tuple[int, bool]:
    """Index of the bias-instability point of an Allan curve ``adev`` (M,) with error bars ``err`` (M,),
    and whether it is resolved: the first running minimum after which the curve rises by more than
    twice the combined error bars before it falls below that minimum again; else the lowest point
    (False: an upper bound). A bump in the middle of the curve (e.g. a disturbance with a period of
    tens of seconds) thus ends the flicker floor even when the last, noisiest points dip lower."""
    for k in range(len(adev)):
        if adev[k] > adev[:k].min(initial=np.inf):
            continue
        later = adev[k + 1 :]
        lower = np.flatnonzero(later < adev[k])
        stop = int(lower[0]) if len(lower) else len(later)
        if np.any(later[:stop] - adev[k] > 2.0 * np.hypot(err[k + 1 : k + 1 + stop], err[k])):
            return k, True
    return int(np.argmin(adev)), False


def static_noise(
    mag: np.ndarray,
    rate_hz: float,
    units: str,
    step=None,
    where: str | None = None,
    line_numbers: np.ndarray | None = None,
) -> StaticNoise:
    """Static analysis of still samples ``mag`` (N, 3) in ``units`` at ``rate_hz`` Hz.

    ``step`` is the quantisation step (scalar or (3,), ``units``); when None it is read off the
    data by :func:`quantisation_step` (and stays None if the data are not on a grid). An axis whose
    samples (almost) never change has no measurable noise: :class:`InputError` (at ``where``), and so
    are extreme samples (named by their ``line_numbers`` (N,) in the file when given).
    """
    from ironcal.fit.extreme import refuse_extreme

    mag = np.asarray(mag, dtype=float)
    refuse_extreme(mag, units, "a noise analysis needs every sample of the still recording", where, line_numbers)
    for i, a in enumerate(AXES):
        changes = int(np.count_nonzero(np.diff(mag[:, i])))
        if changes < 8:
            raise InputError(
                f"the {a} axis changes value only {changes} times in {len(mag)} samples (it starts at "
                f"{mag[0, i]:g} {units}): its noise is below one quantisation step or the axis is stuck, "
                "so no noise can be measured",
                where=where,
                hint="check the sensor's output on that axis, or record at a finer resolution",
            )
    steps: tuple[float, ...] | None
    if step is not None:
        steps, source = tuple(float(s) for s in np.broadcast_to(step, (3,))), "given"
    else:
        found = [quantisation_step(mag[:, i]) for i in range(3)]
        steps, source = (None, "not on a grid")
        if all(found):
            steps, source = tuple(float(s or 0.0) for s in found), "read off the data"
    axes = tuple(_axis_noise(a, mag[:, i], rate_hz, None if steps is None else steps[i]) for i, a in enumerate(AXES))
    white = white_noise_from_differences(mag)
    # no measurable white noise: (almost) every sample on one quantisation level, so still
    ratio = tuple(float(a.std / w) if w > 0 else 1.0 for a, w in zip(axes, white))
    return StaticNoise(
        units=units,
        rate_hz=float(rate_hz),
        n_samples=len(mag),
        step=steps,
        step_source=source,
        axes=axes,
        norm=norm_stats(mag, units),
        spread_ratio=ratio,
    )


def not_still_message(noise: StaticNoise) -> str | None:
    """Why ``noise`` does not describe a still sensor (None when it does)."""
    if noise.still:
        return None
    ratios = ", ".join(f"{r:.3g}" for r in noise.spread_ratio)
    return (
        f"the samples spread {ratios} times their white noise (x, y, z; a still sensor gives about 1): the "
        "sensor moved or drifted during this recording, so the std includes that and the filter advice "
        "does not apply; record the sensor held still"
    )


def recommend_filter(noise: StaticNoise, motion_bandwidth_hz: float = DEFAULT_MOTION_BANDWIDTH_HZ) -> dict:
    """The low-pass that keeps motion up to ``motion_bandwidth_hz`` (Hz) and what it does to the noise.

    The cutoff is the motion bandwidth, raised to 0.443 / tau_min when the Allan deviation shows a
    minimum at tau_min (averaging longer than that gains nothing: drift takes over), and None when it
    would be above 0.8 x Nyquist. The predicted noise after is std x white-noise gain (white part).
    """
    nyquist = noise.rate_hz / 2.0
    floor_hz = max((0.443 / a.bias_tau_s for a in noise.axes if a.bias_resolved), default=0.0)
    cutoff = float(f"{max(motion_bandwidth_hz, floor_hz):.2g}")
    base = {"motion_bandwidth_hz": motion_bandwidth_hz, "rate_hz": noise.rate_hz, "units": noise.units}
    if cutoff > 0.8 * nyquist:
        return {
            **base,
            "cutoff_hz": None,
            "reason": f"a {cutoff:g} Hz cutoff is above 0.8 x Nyquist ({nyquist:.3g} Hz): "
            "at this sample rate a low-pass would remove motion, not noise",
        }
    lp = design_lowpass(cutoff, noise.rate_hz)
    gain = lp.white_noise_gain
    return {
        **base,
        "cutoff_hz": cutoff,
        "filter": lp.to_dict(),
        "reason": f"keeps motion up to {motion_bandwidth_hz:g} Hz"
        + (
            f"; averaging beyond {1 / floor_hz * 0.443:.3g} s gains nothing (Allan minimum)"
            if floor_hz > motion_bandwidth_hz
            else ""
        ),
        "predicted_white_std": [a.white_std * gain for a in noise.axes],
    }


# --- dynamic analysis ---------------------------------------------------------------------------


def _circular_std_deg(angle_deg: np.ndarray) -> float:
    r = np.abs(np.mean(np.exp(1j * np.radians(angle_deg))))
    return float(np.degrees(np.sqrt(-2.0 * np.log(max(r, 1e-300)))))


def dynamic_analysis(
    raw: np.ndarray,
    calibrated: np.ndarray,
    input_units: str,
    output_units: str,
    accel: np.ndarray | None = None,
    true_heading_deg: np.ndarray | None = None,
    still: bool = False,
    gyro_dps: np.ndarray | None = None,
) -> dict:
    """What the calibration changes in a recording: |B| before and after; with ``accel`` (N, 3, g, as
    the calibration uses it) the dip angle (deg) before and after over the quasi-static samples (the
    definition of :func:`ironcal.frames.dip_statistics`, ``gyro_dps`` (N, 3) helping to find them) and
    the heading change (calibrated - raw, deg); with ``true_heading_deg`` (N,) the heading error before
    and after. ``still`` adds the heading's circular standard deviation (deg) before and after: its
    stability at rest."""
    out: dict[str, Any] = {
        "norm": {"before": norm_stats(raw, input_units), "after": norm_stats(calibrated, output_units)}
    }
    if accel is None:
        out["heading"] = None
        return out
    tilt = Tilt.of(accel)  # one accelerometer levels both fields
    static = frames.quasi_static(accel, gyro_dps)
    dips = {k: frames.dip_statistics(v, accel, static) for k, v in (("before", raw), ("after", calibrated))}
    out["dip_deg"] = {
        k: None if d is None else {"mean": d.mean_deg, "std": d.spread_deg, "n_samples": d.n_samples}
        for k, d in dips.items()
    }
    h_raw, h_cal = tilt.magnetic_deg(raw), tilt.magnetic_deg(calibrated)
    change = angle_difference_deg(h_cal, h_raw)
    out["heading"] = {
        "change_rms_deg": float(np.sqrt(np.mean(change**2))),
        "change_max_deg": float(np.abs(change).max()),
    }
    if still:
        out["heading"]["std_deg"] = {"before": _circular_std_deg(h_raw), "after": _circular_std_deg(h_cal)}
    if true_heading_deg is not None:
        err = {k: angle_difference_deg(h, true_heading_deg) for k, h in (("before", h_raw), ("after", h_cal))}
        out["heading"]["error_rms_deg"] = {k: float(np.sqrt(np.mean(e**2))) for k, e in err.items()}
        out["heading"]["error_max_deg"] = {k: float(np.abs(e).max()) for k, e in err.items()}
    return out
