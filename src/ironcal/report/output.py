"""Rendering a :class:`~ironcal.report.build.Report` as a page, and writing the report folder.

The folder holds ``index.html`` (self-contained), one PNG per figure and ``summary.json``. It is
built in a temporary folder beside the destination and renamed into place, so a reader never sees
a half-written report; replacing an existing folder (``force``) moves the old one aside first, so
for a moment neither exists.
"""

import json
import os
from datetime import UTC, datetime
from pathlib import Path

from ironcal import __version__
from ironcal.atomic import release, remove, signals_deferred, sync_folder, temporary_folder, write_error
from ironcal.errors import CalibrationError, InputError
from ironcal.report import html as H
from ironcal.report.build import Report, build_report
from ironcal.report.figures import png_bytes


def _flatten(obj, prefix: str = "") -> list[list]:
    """Rows [key, value] of a nested JSON object, keys dotted; lists of numbers kept on one row."""
    if isinstance(obj, dict):
        rows = []
        for k, v in obj.items():
            rows += _flatten(v, f"{prefix}.{k}" if prefix else str(k))
        return rows
    if isinstance(obj, list) and obj and all(isinstance(v, dict) for v in obj):
        rows = []
        for i, v in enumerate(obj):
            rows += _flatten(v, f"{prefix}[{i}]")
        return rows
    if isinstance(obj, list):
        return [[prefix, ", ".join(H.esc(v) for v in obj)]]
    if isinstance(obj, bool):
        return [[prefix, "yes" if obj else "no"]]
    return [[prefix, obj]]


def _calibration_section(cal: dict) -> str:
    inp, outp = cal["units"]["input"], cal["units"]["output"]
    parts = [
        H.table(
            [
                ["method", cal["method"]],
                ["samples used", cal["n_samples"]],
                ["field norm F", f"{cal['field_norm']:.6g} {outp}"],
                ["field source", cal.get("field", {}).get("source", "")],
                ["frame", cal.get("frame", "")],
            ],
            left=2,
        ),
        f"<h3>offset c [{H.esc(inp)}]</h3>",
        H.table([[f"{v:.6g}" for v in cal["offset"]]], header=["x", "y", "z"], left=0),
        f"<h3>matrix M [{H.esc(outp)}/{H.esc(inp)}]: calibrated = M (raw − c)</h3>",
        H.table([[f"{v:.6g}" for v in row] for row in cal["matrix"]], left=0),
    ]
    return "".join(parts)


def _quality_table(quality) -> str:
    """The checks as a table with a pass/fail column, for a list of {check, value, threshold, unit,
    passed}; any other shape as flattened rows."""
    if not (isinstance(quality, list) and all(isinstance(q, dict) and "check" in q for q in quality)):
        return H.table(_flatten(quality), header=["item", "value"], left=2)
    rows = "".join(
        f"<tr><td class=l>{H.esc(q['check'])}</td>"
        + ("<td class=pass>pass</td>" if q.get("passed") else "<td class=fail>FAIL</td>")
        + f"<td class=l>{H.esc(q.get('value', ''))} {H.esc(q.get('unit', ''))}</td>"
        f"<td class=l>{H.esc(q.get('threshold', ''))}</td></tr>"
        for q in quality
    )
    head = "<tr><th>check</th><th>result</th><th>value and unit</th><th>threshold</th></tr>"
    return f'<div class="scroll"><table>{head}{rows}</table></div>'


def _with_units(rows: list[list]) -> list[list]:
    """Rows [key, value] with each ``<key>_units`` row written after its key's number instead of on
    its own row (``field_rms 8.1e-05`` and ``field_rms_units G`` become ``field_rms 8.1e-05 G``)."""
    numbers = {k for k, v in rows if isinstance(v, (int, float)) and not isinstance(v, bool)}
    units = {
        k.removesuffix("_units"): v for k, v in rows if k.endswith("_units") and k.removesuffix("_units") in numbers
    }
    return [
        [k, f"{v:.6g} {units[k]}" if k in units else v]
        for k, v in rows
        if not (k.endswith("_units") and k.removesuffix("_units") in units)
    ]


def _checks_section(cal: dict) -> str:
    parts = []
    if "quality" in cal:
        parts.append("<h3>Quality checks</h3>" + _quality_table(cal["quality"]))
    if "uncertainty" in cal:
        parts.append(
            "<h3>Uncertainty</h3>"
            + H.table(_with_units(_flatten(cal["uncertainty"])), header=["item", "value"], left=2)
        )
    if not parts:
        parts.append(
            "<p>The calibration file carries no quality checks or uncertainty "
            "(the fitting method did not compute them).</p>"
        )
    return "".join(parts)


def _before_after(summary: dict) -> str:
    dyn = summary["dynamic"]
    b, a = dyn["norm"]["before"], dyn["norm"]["after"]
    rows = [
        ["|B| mean", f"{b['mean']:.5g} {b['units']}", f"{a['mean']:.5g} {a['units']}"],
        ["|B| std", f"{b['std']:.4g} {b['units']}", f"{a['std']:.4g} {a['units']}"],
        [
            "|B| spread (std/mean)",
            *("-" if x["spread_percent"] is None else f"{x['spread_percent']:.3f} %" for x in (b, a)),
        ],
    ]
    dip = dyn.get("dip_deg") or {}
    if dip.get("after") is not None:
        rows.append(
            [
                f"dip angle mean ± std ({dip['after']['n_samples']} quasi-static samples)",
                *(
                    "-" if dip[k] is None else f"{dip[k]['mean']:.3f} ± {dip[k]['std']:.3f} deg"
                    for k in ("before", "after")
                ),
            ]
        )
    heading = dyn.get("heading") or {}
    if "error_rms_deg" in heading:
        rows.append(
            ["heading error RMS (vs truth)", *(f"{heading['error_rms_deg'][k]:.3f} deg" for k in ("before", "after"))]
        )
    out = H.table(rows, header=["", "before", "after"])
    if "change_rms_deg" in heading:
        out += (
            f"<p>The calibration changes the heading by {heading['change_rms_deg']:.3g}° RMS "
            f"(at most {heading['change_max_deg']:.3g}°).</p>"
        )
    cov = summary["coverage"]
    out += (
        f"<p>Coverage: {100 * cov['fraction']:.0f} % of {cov['n_cells']} equal-area cells hold a calibrated "
        f"direction ({cov['empty_cells']} empty).</p>"
    )
    for label, count in summary["flagged"].items():
        out += f"<p>{H.esc(label)}: {count} samples, marked with red crosses.</p>"
    return out


def _flight_section(flight: dict) -> str:
    """Heading against the attitude, |B| with and without the motor term, and the log's instances."""
    h, b = flight["heading_error_vs_attitude_deg_rms"], flight["field_error_uT_std"]
    rows = [
        ["heading − attitude's, RMS", f"{h['before']:.2f} deg ({H.esc(flight['before'])})", f"{h['after']:.2f} deg"],
        ["|B| − F, std", f"{b['without_motor']:.3g} uT (no motor term)", f"{b['with_motor']:.3g} uT"],
    ]
    out = H.table(rows, header=["", "before", "after"])
    if flight.get("instances"):
        out += H.table(
            [
                [i["instance"], H.esc(i["stream"]), i["n_samples"], i.get("device_id") or ""]
                for i in flight["instances"]
            ],
            header=["instance", "stream", "samples", "device id"],
        )
    return out


def _static_section(static: dict) -> str:
    raw, cal = static["noise_raw"], static["noise_calibrated"]
    rows = []
    in_ut = raw["units"] != "uT" and raw["axes"]["x"].get("std_uT") is not None  # a µT column too
    for axis in ("x", "y", "z"):
        r, c = raw["axes"][axis], cal["axes"][axis]
        rows.append(
            [axis, f"{r['mean']:.6g}", f"{r['std']:.4g}"]
            + ([f"{r['std_uT']:.4g}"] if in_ut else [])
            + [
                "–" if r["std_lsb"] is None else f"{r['std_lsb']:.3g}",
                f"{c['std']:.4g}",
                f"{c['white_noise_density_per_sqrt_hz']:.4g}",
                f"{'' if c['bias_instability_resolved'] else '≤ '}{c['bias_instability']:.3g} "
                f"@ {c['bias_instability_tau_s']:.3g} s",
            ]
        )
    ru, cu = H.esc(raw["units"]), H.esc(cal["units"])
    step = raw["step"]
    out = (
        f"<p>{raw['n_samples']} samples, {raw['duration_s']:.4g} s at {raw['rate_hz']:.4g} Hz; "
        f"quantisation step {'unknown' if step is None else ', '.join(f'{s:.4g}' for s in step) + ' ' + ru} "
        f"({H.esc(raw['step_source'])}).</p>"
    )
    if not raw.get("still", True):
        ratios = ", ".join(f"{r:.3g}" for r in raw["spread_to_white_ratio"])
        out += (
            f"<p class=warn>This recording does not look still: its samples spread {ratios} times their white "
            "noise (x, y, z; about 1 for a still sensor). The sensor moved or drifted, so the std below includes "
            "that and the filter advice does not apply.</p>"
        )
    if static["timing_irregularity"] > 0.05:
        out += (
            f"<p class=warn>{100 * static['timing_irregularity']:.0f} % of the sample intervals are more than "
            "50 % off the median: the Allan deviation and the filter assume the mean rate.</p>"
        )
    out += H.table(
        rows,
        header=["axis", f"raw mean [{ru}]", f"raw std [{ru}]"]
        + (["raw std [µT]"] if in_ut else [])
        + [
            "raw std [LSB]",
            f"calibrated std [{cu}]",
            f"calibrated white noise [{cu}/√Hz]",
            f"calibrated bias instability [{cu}]",
        ],
    )
    rec = static["recommended_filter"]
    if rec["cutoff_hz"] is None:
        out += f"<p>Recommended filter: none ({H.esc(rec['reason'])}).</p>"
    else:
        out += (
            f"<p>Recommended filter: zero-phase Butterworth low-pass at {rec['cutoff_hz']:g} Hz "
            f"({H.esc(rec['reason'])}); <code>ironcal filter --cutoff {rec['cutoff_hz']:g}</code>.</p>"
        )
        if "measured_std_after" in rec:
            out += H.table(
                [
                    [a, f"{b:.4g}", f"{f:.4g}"]
                    for a, b, f in zip("xyz", rec["measured_std_before"], rec["measured_std_after"])
                ],
                header=["axis", f"calibrated std [{cu}]", f"after the low-pass [{cu}]"],
            )
    heading = static["analysis"].get("heading")
    if heading and "std_deg" in heading:
        out += (
            f"<p>Heading at rest: std {heading['std_deg']['before']:.3g}° raw, "
            f"{heading['std_deg']['after']:.3g}° calibrated.</p>"
        )
    return out


def render(report: Report, interactive: bool = False) -> tuple[str, dict[str, bytes]]:
    """The HTML page and the PNG of each figure (by name); ``interactive`` adds the rotatable 3-D figures
    (:mod:`ironcal.report.interactive`: plotly.js inlined once)."""
    pngs = {name: png_bytes(fig) for name, _, fig in report.figures}
    s = report.summary
    cal = s["calibration"]
    rec = s["recording"]
    meta = [
        f"{rec['source']}: {rec['n_samples']} samples in {rec['units']}"
        + (f" at {rec['rate_hz']:.4g} Hz" if rec["rate_hz"] else ""),
        f"ironcal {__version__}, {datetime.now(UTC).isoformat(timespec='seconds')}",
    ]
    warnings = cal.get("warnings") or []
    sections = []
    if warnings:
        sections.append(
            (
                "Warnings",
                "".join(f"<p class=warn>{H.esc(w if isinstance(w, str) else json.dumps(w))}</p>" for w in warnings),
            )
        )
    sections += [
        ("Calibration", _calibration_section(cal)),
        ("Checks and uncertainty", _checks_section(cal)),
        ("Before and after", _before_after(s)),
    ]
    if "flight" in s:
        sections.append(("Flight", _flight_section(s["flight"])))
    if "static" in s:
        sections.append(("Static analysis (still recording)", _static_section(s["static"])))
    if interactive:
        from ironcal.report.interactive import rotatable_figures

        if report.points is None:
            raise ValueError("the rotatable figures need the report's points (build_report sets them)")
        sections.append(("Rotatable 3-D figures", rotatable_figures(report.points, cal)))
    sections.append(("Figures", "".join(H.figure(pngs[n], c, n) for n, c, _ in report.figures)))
    sections.append(("Notes", "<ul>" + "".join(f"<li>{H.esc(n)}</li>" for n in s["notes"]) + "</ul>"))
    return H.page("ironcal calibration report", meta, sections, s), pngs


def render_html(report: Report) -> str:
    """The self-contained HTML page of ``report``."""
    return render(report)[0]


def check_report_folder(out_dir, *, force: bool, inputs: tuple = ()) -> Path:
    """Refuse a destination that is a file, holds an input, or is a non-empty folder (unless ``force``)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(
            "the report destination is a file, not a folder", where=str(out), hint="give a folder name for -o"
        )
    for src in inputs:
        if (
            src is not None
            and out.exists()
            and Path(src).exists()
            and Path(src).resolve().is_relative_to(out.resolve())
        ):
            raise InputError(
                f"the report folder holds an input file ({src})",
                where=str(out),
                hint="write the report to another folder; ironcal never overwrites its input",
            )
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError(
            "the report folder exists and is not empty",
            where=str(out),
            hint="pass --force to replace it, or choose another folder",
        )
    if not out.parent.is_dir():
        raise InputError("the folder to hold the report does not exist", where=str(out.parent))
    return out


def _write_file(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def write_report(
    recording,
    calibration,
    out_dir,
    static=None,
    truth=None,
    *,
    force: bool = False,
    rate_hz: float | None = None,
    inputs: tuple = (),
    interactive: bool = False,
) -> Path:
    """Build the report of ``recording`` calibrated by ``calibration`` and write it to ``out_dir``.

    ``static``: a still :class:`~ironcal.recording.Recording` of the same sensor; ``truth``: the
    simulator's :class:`~ironcal.sim.Truth`; ``rate_hz``: sample rate (Hz) for recordings without
    times; ``inputs``: input file paths the folder must not hold; ``interactive``: index.html also holds
    the rotatable 3-D figures (plotly.js inlined; needs ``pip install 'ironcal[live]'``). Returns the path of
    index.html.
    """
    out = check_report_folder(out_dir, force=force, inputs=inputs)
    if interactive:
        from ironcal.report.interactive import plotly_js

        plotly_js()  # refuse before the work when plotly is not installed
    report = build_report(recording, calibration, static=static, truth=truth, rate_hz=rate_hz)
    page, pngs = render(report, interactive)
    try:
        summary = json.dumps(report.summary, indent=2, allow_nan=False) + "\n"
    except ValueError:
        raise CalibrationError(
            "the report's figures hold a number that is not finite (an overflow): nothing was written",
            where=str(out),
            hint="check the calibration against the recording with `ironcal check`",
        ) from None
    kept = f"the report folder {out} is unchanged" if out.exists() else "nothing was written"
    try:
        tmp = temporary_folder(out)
    except OSError as exc:
        raise write_error(exc, out, kept) from None
    try:
        for name, data in pngs.items():
            _write_file(tmp / f"{name}.png", data)
        _write_file(tmp / "summary.json", summary.encode())
        _write_file(tmp / "index.html", page.encode())
        os.chmod(tmp, 0o755)
        sync_folder(tmp)  # its entries, before the folder gets its name
        with signals_deferred():
            if out.exists():
                old = temporary_folder(out, ".old")
                os.replace(out, old)
                try:
                    os.replace(tmp, out)
                except OSError:
                    os.replace(old, out)  # the old report back where it was
                    release(old)
                    raise
                remove(old)
            else:
                os.replace(tmp, out)
            release(tmp)
        sync_folder(out.parent)
    except OSError as exc:
        remove(tmp)
        raise write_error(exc, out, kept) from None
    except BaseException:
        remove(tmp)
        raise
    return out / "index.html"
