"""The report's figures: matplotlib Figure objects (Agg canvas), one function per figure.

Every function takes arrays and returns a :class:`matplotlib.figure.Figure`; nothing is shown or
written here (see :func:`png_bytes`). One style for all: before = orange, after = blue, flagged
samples = red crosses, units in every axis label. Every figure is :data:`WIDTH_IN` wide with
text of 8-10 pt, so that shown across a phone's screen (about 380 CSS px) its text is still about
9 px high; multi-panel figures stack their panels rather than set them side by side where they can.
Scatter plots of many samples draw a
deterministic subsample (evenly spaced rows, :func:`subsample`) and say so in their title;
line and histogram plots use every sample.
"""

import io
from contextlib import contextmanager
from typing import TYPE_CHECKING, Literal, cast

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.layout_engine import PlaceHolderLayoutEngine
from matplotlib.ticker import MaxNLocator

from ironcal.heading import angle_difference_deg
from ironcal.noise import FLICKER_FLOOR_FACTOR
from ironcal.vectors import row_norms

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d.axes3d import Axes3D

BEFORE = "#E69F00"
AFTER = "#0072B2"
FLAGGED = "#D62728"
TRUTH = "#333333"
#: Most samples drawn in a 3-D scatter and in a map scatter.
MAX_SCATTER_3D = 3000
MAX_SCATTER_MAP = 20000
#: PNG resolution (dots per inch): 780 px across for a figure of WIDTH_IN, sharp on a phone's dense screen.
DPI = 150
#: Width of every figure, inches: the page shows it across the column (at most 36 rem), so text keeps its
#: size relative to the screen.
WIDTH_IN = 5.2
_RC = {
    "font.size": 10,
    "axes.titlesize": 10,
    "axes.labelsize": 10,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8.5,
    "legend.framealpha": 0.8,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "figure.titlesize": 10.5,
    "lines.linewidth": 0.8,
    "axes.spines.top": False,
    "axes.spines.right": False,
}
AXES = ("x", "y", "z")


@contextmanager
def _style():
    with rc_context(_RC):
        yield


def _figure(height: float, layout: Literal["constrained", "compressed", "tight"] | None = "constrained") -> Figure:
    fig = Figure(figsize=(WIDTH_IN, height), dpi=DPI, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """The figure rendered as PNG (Agg).

    A figure with a layout engine is laid out once here, and saved with the engine off: ``savefig`` would
    otherwise draw the whole figure once without rendering only to run the engine (then turn it off and
    draw for real), a third to a half of its time. The same layout, the same bytes."""
    buf = io.BytesIO()
    with _style():
        engine = fig.get_layout_engine()
        if engine is None or isinstance(engine, PlaceHolderLayoutEngine):
            fig.savefig(buf, format="png", dpi=DPI)
            return buf.getvalue()
        engine.execute(fig)
        fig.set_layout_engine("none")
        try:
            fig.savefig(buf, format="png", dpi=DPI)
        finally:
            fig.set_layout_engine(engine)
    return buf.getvalue()


def subsample(n: int, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` evenly spaced rows of ``n`` (all rows when n <= max_points)."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


#: Points drawn per line of a time series: every sample of a recording of up to this many; beyond, each line
#: is drawn through the minimum and maximum of consecutive blocks of samples (its envelope, as a dense line
#: would look at this resolution).
MAX_LINE_POINTS = 20000
#: Blocks of such an envelope: a panel is about 300 px wide, so two or more per pixel column. Agg's time
#: grows with the strokes drawn (a line of 20 000 points 0.3 s, of 2 000 points 0.1 s).
ENVELOPE_BLOCKS = 600


def envelope(x: np.ndarray, y: np.ndarray, max_points: int = MAX_LINE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """The points (x, y) of a line to draw: all of them when there are at most ``max_points``, otherwise per
    block of samples (at most :data:`ENVELOPE_BLOCKS` blocks) its first x with the block's minimum and its last
    x with its maximum."""
    n = len(y)
    if n <= max_points:
        return x, y
    k = int(np.ceil(n / min(ENVELOPE_BLOCKS, max_points // 2)))
    m = n // k
    yb = y[: m * k].reshape(m, k)
    xb = x[: m * k].reshape(m, k)
    xs = np.column_stack([xb[:, 0], xb[:, -1]]).ravel()
    ys = np.column_stack([yb.min(axis=1), yb.max(axis=1)]).ravel()
    return np.concatenate([xs, x[m * k :]]), np.concatenate([ys, y[m * k :]])


def _shown(n: int, idx: np.ndarray) -> str:
    return "" if len(idx) == n else f"\n(every {n / len(idx):.3g}th sample drawn: {len(idx)} of {n})"


def _unit_sphere_mesh(n_lat: int = 13, n_lon: int = 25) -> np.ndarray:
    """Unit vectors (n_lat, n_lon, 3) on a latitude-longitude grid."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat)[:, None]
    lon = np.linspace(-np.pi, np.pi, n_lon)[None, :]
    return np.stack(np.broadcast_arrays(np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)), axis=-1)


def _scatter3d(
    fig: Figure,
    points: np.ndarray,
    surface: np.ndarray,
    units: str,
    title: str,
    flagged: dict,
    colour: str,
    surface_label: str,
) -> Figure:
    idx = subsample(len(points), MAX_SCATTER_3D)
    ax = cast("Axes3D", fig.add_axes((0.0, 0.0, 1.0, 0.9), projection="3d"))  # typed as plain Axes
    if surface.ndim == 2:  # a curve (k, 3)
        ax.plot(surface[:, 0], surface[:, 1], surface[:, 2], color=TRUTH, linewidth=1.2, label=surface_label)
    else:  # a surface (n_lat, n_lon, 3)
        ax.plot_wireframe(
            surface[..., 0],
            surface[..., 1],
            surface[..., 2],
            color=TRUTH,
            linewidth=0.4,
            alpha=0.5,
            label=surface_label,
        )
    ax.scatter(
        points[idx, 0], points[idx, 1], points[idx, 2], s=2, color=colour, alpha=0.6, depthshade=False, label="samples"
    )
    for label, where in flagged.items():
        f = points[where]
        ax.scatter(
            f[:, 0], f[:, 1], f[:, 2], s=16, marker="x", color=FLAGGED, depthshade=False, label=f"{label} ({len(f)})"
        )
    centre = (points.max(axis=0) + points.min(axis=0)) / 2
    half = max(float(np.ptp(points, axis=0).max()), float(np.ptp(surface.reshape(-1, 3), axis=0).max())) / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1), zoom=0.85)  # room for the axis labels inside the figure
    for setter, a in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), AXES):
        setter(f"$m_{a}$ [{units}]", labelpad=8)
    ax.tick_params(axis="z", pad=6)  # else the z tick labels' minus signs sit under the tick marks
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))  # tick labels that do not run into each other
    fig.suptitle(title + _shown(len(points), idx))
    ax.legend(loc="upper left")
    return fig


def ellipsoid_figure(
    raw: np.ndarray,
    offset: np.ndarray,
    matrix: np.ndarray,
    field_norm: float,
    units: str,
    flagged: dict | None = None,
    horizontal_only: bool = False,
) -> Figure:
    """Raw samples (N, 3) in ``units`` and the fitted ellipsoid (v-c)^T A (v-c) = 1, A = M^T M / F^2.

    The surface is drawn as c + F M^-1 u over unit vectors u. A horizontal-only calibration (a
    level turn) determines no vertical scale: only its ellipse is drawn, u = (cos t, sin t, 0) in
    the calibrated frame. ``flagged`` maps a label to row indices.
    """
    with _style():
        if horizontal_only:
            t = np.linspace(0.0, 2.0 * np.pi, 181)
            u, title, label = (
                np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)]),
                "Raw samples and the fitted ellipse (horizontal calibration)",
                "fitted ellipse",
            )
        else:
            u, title, label = _unit_sphere_mesh(), "Raw samples and the fitted ellipsoid", "fitted ellipsoid"
        surface = offset + field_norm * u @ np.linalg.inv(matrix).T
        return _scatter3d(_figure(5.4, layout=None), raw, surface, units, title, flagged or {}, BEFORE, label)


def sphere_figure(calibrated: np.ndarray, field_norm: float, units: str, flagged: dict | None = None) -> Figure:
    """Calibrated samples (N, 3) in ``units`` and the sphere of radius F = ``field_norm``."""
    with _style():
        return _scatter3d(
            _figure(5.4, layout=None),
            calibrated,
            field_norm * _unit_sphere_mesh(),
            units,
            f"Calibrated samples and the sphere |B| = {field_norm:.4g} {units}",
            flagged or {},
            AFTER,
            f"sphere, radius {field_norm:.4g} {units}",
        )


def time_series_figure(
    t: np.ndarray | None,
    raw: np.ndarray,
    calibrated: np.ndarray,
    input_units: str,
    output_units: str,
    title: str,
    filtered: np.ndarray | None = None,
    filter_label: str = "",
) -> Figure:
    """Each axis over time (s; sample number without times, or with times that do not increase or span
    no finite interval), raw (left) and calibrated (right); ``filtered`` (N, 3, output units), when given, is
    drawn over the calibrated samples."""
    if t is not None and not (len(t) and np.isfinite(t[-1] - t[0]) and np.all(np.diff(t) >= 0)):
        t = None  # no time axis to draw on: the sample number instead
    with _style():
        fig = _figure(6.4)
        axs = fig.subplots(3, 2, sharex=True)
        x = np.arange(len(raw)) if t is None else t - t[0]
        for i, a in enumerate(AXES):
            for col, (data, units, colour, label) in enumerate(
                ((raw, input_units, BEFORE, "raw"), (calibrated, output_units, AFTER, "calibrated"))
            ):
                ax = axs[i, col]
                ax.plot(*envelope(x, data[:, i]), color=colour)
                ax.set_ylabel(f"$m_{a}$ {label} [{units}]")
                std = float(data[:, i].std())
                ax.set_title(f"mean {data[:, i].mean():.4g}, std {std:.3g} {units}", fontsize=8, loc="left")
            if filtered is not None:
                label = f"{filter_label}: std {filtered[:, i].std():.3g} {output_units}"
                axs[i, 1].plot(*envelope(x, filtered[:, i]), color=TRUTH, linewidth=1.0, label=label)
                axs[i, 1].set_title(f"{axs[i, 1].get_title(loc='left')}\n{label} (black)", fontsize=8, loc="left")
        for col in range(2):
            axs[2, col].set_xlabel("sample number" if t is None else "time [s]")
        fig.suptitle(f"{title}\nraw (left, orange) and calibrated (right, blue)")
        return fig


def norm_histogram_figure(
    raw: np.ndarray, calibrated: np.ndarray, input_units: str, output_units: str, field_norm: float, field_label: str
) -> Figure:
    """Histograms of |B| before (``input_units``) and after (``output_units``), F marked on the latter.

    The axis spans the central 99 % of the samples plus 10 %, so a few spikes do not squash the
    histogram; the legend counts the samples beyond it.
    """
    with _style():
        fig = _figure(5.6)
        axs = fig.subplots(2, 1)
        for ax, data, units, colour, label in (
            (axs[0], raw, input_units, BEFORE, "raw"),
            (axs[1], calibrated, output_units, AFTER, "calibrated"),
        ):
            norm = row_norms(data)
            lo, hi = np.percentile(norm, [0.5, 99.5])
            lo, hi = lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)
            beyond = int(np.sum((norm < lo) | (norm > hi)))
            ax.hist(
                norm,
                bins=80,
                range=(lo, hi),
                color=colour,
                alpha=0.85,
                label=f"{label}: spread {100 * norm.std() / norm.mean():.3g} %"
                + (f"\n{beyond} samples beyond the axis" if beyond else ""),
            )
            ax.set_xlabel(f"|B| {label} [{units}]")
            ax.set_ylabel("samples [count]")
        axs[1].axvline(
            field_norm, color=TRUTH, linestyle="--", label=f"F = {field_norm:.4g} {output_units} ({field_label})"
        )
        axs[0].set_title("|B| before calibration")
        axs[1].set_title("|B| after calibration")
        for ax in axs:
            ax.legend(loc="best")
        return fig


def _lon_lat(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth in the sensor x-y plane and elevation towards +z, radians, of vectors (N, 3)."""
    r = row_norms(v)
    return np.arctan2(v[:, 1], v[:, 0]), np.arcsin(np.clip(v[:, 2] / r, -1, 1))


def _map_axes(fig: Figure, position=111):
    ax = fig.add_subplot(position, projection="mollweide")
    ax.tick_params(axis="x", labelsize=7.5, labelcolor="#555555")
    ax.set_xlabel("azimuth in the sensor x-y plane [deg]")
    ax.set_ylabel("elevation towards +z [deg]")
    return ax


def residual_map_figure(calibrated: np.ndarray, field_norm: float, units: str, flagged: dict | None = None) -> Figure:
    """|B| - F (``units``) of calibrated samples (N, 3) against their direction in the sensor frame,
    on an equal-area (Mollweide) map."""
    with _style():
        fig = _figure(4.2)
        ax = _map_axes(fig)
        idx = subsample(len(calibrated), MAX_SCATTER_MAP)
        lon, lat = _lon_lat(calibrated[idx])
        resid = np.linalg.norm(calibrated[idx], axis=1) - field_norm
        lim = float(np.percentile(np.abs(resid), 99)) or 1.0
        sc = ax.scatter(lon, lat, c=resid, s=3, cmap="coolwarm", vmin=-lim, vmax=lim)
        for label, where in (flagged or {}).items():
            flon, flat = _lon_lat(calibrated[where])
            ax.scatter(flon, flat, s=16, marker="x", color=FLAGGED, label=f"{label} ({len(where)})")
            ax.legend(loc="lower right")
        fig.colorbar(sc, ax=ax, shrink=0.7, location="bottom", label=f"|B| − F [{units}]")
        ax.set_title("Residual |B| − F against orientation\n(calibrated direction)" + _shown(len(calibrated), idx))
        return fig


def _cell_polygons(cells) -> list[list[np.ndarray]]:
    """Outlines (k, 2) of each cell of a :class:`~ironcal.coverage.SphereCells` in (azimuth, elevation)
    radians, azimuth in [-pi, pi]: one, or two for a cell crossing azimuth pi (split in two)."""
    out = []
    lat = np.arcsin(np.clip(cells.z_edges, -1, 1))
    for zone, n in enumerate(cells.sectors):
        lo, hi = lat[zone], lat[zone + 1]
        for k in range(n):
            a, b = 2 * np.pi * k / n, 2 * np.pi * (k + 1) / n
            pieces = [(a, b)] if b <= np.pi or a >= np.pi else [(a, np.pi), (np.pi, b)]
            polys = []
            for p, q in pieces:
                shift = -2 * np.pi if p >= np.pi else 0.0
                edge = np.linspace(p, q, max(2, int(8 * (q - p)) + 2)) + shift
                polys.append(
                    np.vstack(
                        [
                            np.column_stack([edge, np.full_like(edge, lo)]),
                            np.column_stack([edge[::-1], np.full_like(edge, hi)]),
                        ]
                    )
                )
            out.append(polys)
    return out


def coverage_figure(cells, counts: np.ndarray, n_samples: int) -> Figure:
    """Samples per equal-area cell (``cells`` from :func:`ironcal.coverage.sphere_cells`, ``counts``
    (n_cells,)) on an equal-area (Mollweide) map of calibrated directions in the sensor frame; empty
    cells hatched red. Each patch carries its cell index and count (``ironcal_cell``, ``ironcal_count``)."""
    with _style():
        fig = _figure(4.2)
        ax = _map_axes(fig)
        cmap = LinearSegmentedColormap.from_list("density", ["#DCEAF5", AFTER])
        top = max(1, int(counts.max()))
        for cell, (count, polys) in enumerate(zip(counts, _cell_polygons(cells))):
            for poly in polys:
                if count:
                    patch = ax.fill(poly[:, 0], poly[:, 1], color=cmap(count / top), edgecolor="white", linewidth=0.5)[
                        0
                    ]
                else:
                    patch = ax.fill(
                        poly[:, 0], poly[:, 1], facecolor="white", edgecolor=FLAGGED, hatch="xx", linewidth=0.5
                    )[0]
                patch.ironcal_cell, patch.ironcal_count = cell, int(count)
        sm = ScalarMappable(norm=Normalize(0, top), cmap=cmap)
        fig.colorbar(sm, ax=ax, shrink=0.7, location="bottom", label="samples per cell [count]")
        full = counts > 0
        ax.set_title(
            f"Coverage: {int(full.sum())} of {len(counts)} equal-area cells hold samples "
            f"({100 * full.mean():.0f} %),\n{n_samples} samples; empty cells hatched red"
        )
        return fig


def heading_figure(
    heading_cal_deg: np.ndarray,
    heading_raw_deg: np.ndarray,
    true_heading_deg: np.ndarray | None = None,
    n_total: int | None = None,
) -> Figure:
    """Heading error (deg) against heading (deg, 0-360), tilt-compensated, body x axis, magnetic.

    Without a true heading: one panel, raw - calibrated (what the calibration corrects; labelled a
    heading change, not an error). With it: raw - true above and calibrated - true below, each on
    its own scale. ``n_total``: the headings given are already the :func:`subsample` of that many
    samples (so only those need computing).
    """
    with _style():
        idx = subsample(len(heading_cal_deg), MAX_SCATTER_MAP)
        if true_heading_deg is None:
            ref, panels, xlabel = (
                heading_cal_deg[idx],
                [(heading_raw_deg, BEFORE, "raw − calibrated")],
                "calibrated heading [deg]",
            )
        else:
            ref, xlabel = true_heading_deg[idx], "true heading [deg]"
            panels = [(heading_raw_deg, BEFORE, "raw − true"), (heading_cal_deg, AFTER, "calibrated − true")]
        fig = _figure(1.6 + 1.9 * len(panels))
        axs = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
        for ax, (heading, colour, label) in zip(axs, panels):
            err = angle_difference_deg(heading[idx], ref)
            ax.scatter(ref, err, s=3, color=colour, label=f"{label}: RMS {np.sqrt(np.mean(err**2)):.3g} deg")
            ax.axhline(0, color=TRUTH, linewidth=0.6)
            ax.set_ylabel("heading change [deg]" if true_heading_deg is None else "heading error [deg]")
            ax.legend(loc="upper right", markerscale=3)
        axs[-1].set_xlabel(xlabel)
        axs[-1].set_xlim(0, 360)
        axs[-1].set_xticks(range(0, 361, 45))
        axs[0].set_title(
            (
                "Tilt-compensated heading: the change made by the calibration"
                if true_heading_deg is None
                else "Tilt-compensated heading error"
            )
            + _shown(n_total or len(heading_cal_deg), np.arange(len(idx)) if n_total else idx)
        )
        return fig


def allan_figure(noise) -> Figure:
    """Allan deviation (units) against averaging time (s) per axis of a :class:`~ironcal.noise.StaticNoise`,
    with each axis's white-noise line and bias-instability point."""
    with _style():
        fig = _figure(5.4)
        ax = fig.add_subplot()
        colours = ("#0072B2", "#009E73", "#CC79A7")
        u = noise.units
        for a, colour in zip(noise.axes, colours):
            ax.loglog(
                a.taus_s,
                a.adev,
                "o-",
                markersize=3,
                color=colour,
                label=f"{a.axis}: white {a.white_density:.3g} {u}/√Hz, bias instability "
                f"{'' if a.bias_resolved else '≤ '}{a.bias_instability:.3g} {u} at {a.bias_tau_s:.3g} s",
            )
            ax.loglog(a.taus_s, a.white_density / np.sqrt(a.taus_s), ":", color=colour, label="_white")
            ax.plot(
                a.bias_tau_s,
                a.bias_instability * FLICKER_FLOOR_FACTOR,
                "v" if a.bias_resolved else "^",
                color=colour,
                markersize=8,
                label="_bias",
            )
        ax.set_xlabel("averaging time τ [s]")
        ax.set_ylabel(f"Allan deviation [{u}]")
        fig.legend(
            loc="outside lower center",
            fontsize=8,
            title="dotted: white noise N/√τ; ▼ bias-instability point (▲: not reached, a bound)",
            title_fontsize=8,
        )
        ax.set_title(f"Allan deviation of the still recording\n({noise.n_samples} samples at {noise.rate_hz:.4g} Hz)")
        return fig
