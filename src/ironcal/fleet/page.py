"""The fleet page ``fleet.html``: the batch at a glance, one self-contained document like the report.

Figures are embedded PNGs drawn at the report's phone width (:mod:`ironcal.report.figures`); the table
of devices sorts by any column when its heading is tapped (a short inline script; without scripts the
table is in the order flagged first, then by device id). No network is needed to read it.
"""

import html
import math
import os
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

from ironcal import __version__
from ironcal.atomic import atomic_write
from ironcal.fleet.family import CATEGORIES, LIMIT, Scale, rule_text, shown
from ironcal.report import html as H

#: Most devices listed in the page's table (every device is in results.csv).
MAX_TABLE_ROWS = 5000

_SORT_SCRIPT = """<style>th[data-col]{cursor:pointer}th[data-dir=asc]::after{content:" ▲"}
th[data-dir=desc]::after{content:" ▼"}tr.flag td{background:#fdecea}</style><script>
document.addEventListener("DOMContentLoaded",()=>{document.querySelectorAll("table.sortable th").forEach((th,i)=>{
th.dataset.col=i;th.addEventListener("click",()=>{const t=th.closest("table"),b=t.tBodies[0],up=th.dataset.dir!=="asc";
t.querySelectorAll("th").forEach(h=>delete h.dataset.dir);th.dataset.dir=up?"asc":"desc";
const key=r=>{const c=r.cells[i],v=c.dataset.v??c.textContent;if(v===""||v==="\u2013")return null;
const n=Number(v);return isNaN(n)?v:n};
[...b.rows].map(r=>[key(r),r]).sort(([a],[c])=>{if(a===null||c===null)return(a===null)-(c===null);
const d=typeof a===typeof c?(a<c?-1:a>c?1:0):typeof a==="number"?-1:1;return up?d:-d})
.forEach(([,r])=>b.appendChild(r))})})});</script>"""

#: (column, heading, format) of the page's table.
TABLE = (
    ("device_id", "device", None),
    ("status", "status", None),
    ("flagged", "flagged", None),
    ("offset_x", "offset x", "{:.2f}"),
    ("offset_y", "offset y", "{:.2f}"),
    ("offset_z", "offset z", "{:.2f}"),
    ("input_units", "offset unit", None),
    ("anisotropy_percent", "soft iron %", "{:.2f}"),
    ("spread_before_percent", "|B| spread before %", "{:.2f}"),
    ("spread_after_percent", "|B| spread after %", "{:.3f}"),
    ("dip_spread_deg", "dip spread °", "{:.2f}"),
    ("heading_error_deg", "heading error °", "{:.3f}"),
    ("model", "model", None),
    ("samples", "samples", "{:d}"),
    ("duration_s", "time s", "{:.2f}"),
)


def write_page(rows: list[dict], scales: list[Scale], common: dict, path: str | os.PathLike) -> Path:
    """Write ``fleet.html`` for the batch's ``rows`` (flags set by :func:`ironcal.fleet.family.flag`)."""
    out = Path(path)
    with atomic_write(out) as f:
        f.write(render(rows, scales, common))
    return out


def render(rows: list[dict], scales: list[Scale], common: dict) -> str:
    """The page's HTML."""
    status = Counter(r["status"] for r in rows)
    flagged = [r for r in rows if r.get("flagged")]
    meta = [
        f"{len(rows)} recordings: {status['ok']} calibrated, {status['refused']} refused, {status['error']} "
        f"unreadable or failed; {len(flagged)} flagged",
        f"written {datetime.now(UTC).isoformat(timespec='seconds')} by ironcal {__version__}",
    ]
    sections = [
        ("Out of family", _flagged_section(flagged)),
        ("The rule", _rule_section(scales, common)),
        ("Distributions", _figures(rows, scales)),
        ("Every device", _table(rows)),
    ]
    summary = {
        "recordings": len(rows),
        "status": dict(status),
        "flagged": [r["device_id"] for r in flagged],
        "limit_robust_sigma": LIMIT,
        "scales": {
            s.feature.column: {"median": s.median, "robust_sigma": s.sigma, "scale_used": s.scale, "devices": s.n}
            for s in scales
        },
        "fleet_majority": {k: v for k, v in common.items()},
    }
    return H.page("ironcal fleet", meta, sections, summary, head=_SORT_SCRIPT)


def _flagged_section(flagged: list[dict]) -> str:
    if not flagged:
        return "<p>No device is out of family, and every recording was calibrated.</p>"
    items = "".join(f"<li><b>{H.esc(r['device_id'])}</b>{_status_label(r)}: {H.esc(_short(r))}</li>" for r in flagged)
    return f"<ul>{items}</ul>"


def _status_label(row: dict) -> str:
    """`` (status)`` unless the reason begins with it (a refused row's does)."""
    return "" if _short(row).startswith(row["status"]) else f" ({H.esc(row['status'])})"


def _short(row: dict) -> str:
    """The flag's reason without the recording's path (the table has it)."""
    return (row.get("flag_reason") or "").replace(f"{row['path']}: ", "")


def _rule_section(scales: list[Scale], common: dict) -> str:
    text = f"<p>{H.esc(rule_text())}</p>"
    if not scales:
        return text + "<p>Too few calibrated devices for a family: nothing is flagged by the rule.</p>"
    rows = [
        [
            s.feature.label,
            f"{s.median:.4g} {s.feature.unit}",
            f"{s.sigma:.3g}",
            f"{s.scale:.3g}" + (" (floor)" if s.scale > s.sigma else ""),
            f"{s.median - LIMIT * s.scale:.4g} to {s.median + LIMIT * s.scale:.4g}"
            if not s.feature.upper_only
            else f"up to {s.median + LIMIT * s.scale:.4g}",
            s.n,
        ]
        for s in scales
    ]
    table = H.table(rows, header=["figure", "fleet median", "robust sigma", "scale used", "in family", "devices"])
    labels = dict(CATEGORIES)
    shared = "".join(f"<li>{H.esc(labels[k])}: {H.esc(shown(v))}</li>" for k, v in common.items())
    return text + table + (f"<p>Shared by most of the fleet:</p><ul>{shared}</ul>" if shared else "")


def _figures(rows: list[dict], scales: list[Scale]) -> str:
    from ironcal.fleet.figures import distribution_figures
    from ironcal.report.figures import png_bytes

    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return "<p>No device was calibrated.</p>"
    parts = []
    for name, fig, caption in distribution_figures(ok, scales):
        parts.append(H.figure(png_bytes(fig), caption, name))
    return "".join(parts)


def _table(rows: list[dict]) -> str:
    ordered = sorted(rows, key=lambda r: (not r.get("flagged"), r["device_id"]))
    listed = ordered[:MAX_TABLE_ROWS]
    head = "".join(f"<th>{H.esc(h)}</th>" for _, h, _ in TABLE)
    body = "".join(_tr(r) for r in listed)
    note = (
        f"<p>{len(listed)} of {len(rows)} devices shown (flagged first); results.csv has every one.</p>"
        if len(listed) < len(rows)
        else "<p>Tap a column's heading to sort by it; tap again to reverse.</p>"
    )
    return f'{note}<div class="scroll"><table class="sortable"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def _tr(row: dict) -> str:
    cells = []
    for column, _, fmt in TABLE:
        value = row.get(column)
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            cells.append("<td>–</td>")
        elif isinstance(value, bool):
            cells.append(f"<td>{'yes' if value else ''}</td>")
        elif fmt is not None and isinstance(value, int | float):
            cells.append(f'<td data-v="{value!r}">{fmt.format(value)}</td>')
        else:
            cells.append(f"<td class=l>{html.escape(str(value))}</td>")
    return f"<tr{' class=flag' if row.get('flagged') else ''}>{''.join(cells)}</tr>"
