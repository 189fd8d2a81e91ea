"""The live terminal display of ``ironcal acquire`` and ``ironcal board-fit`` (rich): counters, coverage and its
map, a turn hint."""

import numpy as np
from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from ironcal.coverage import Coverage
from ironcal.serial.acquire import CoverageTracker, Recorder

MAP_WIDTH = 48


def coverage_map(cov: Coverage, width: int = MAP_WIDTH) -> list[str]:
    """One text row per zone, north (+z) first: '#' a covered cell, '.' an empty one, by longitude."""
    cells = cov.cells
    rows = []
    lon = (np.arange(width) + 0.5) / width
    for zone in range(len(cells.sectors) - 1, -1, -1):
        index = cells.first[zone] + np.minimum((lon * cells.sectors[zone]).astype(int), cells.sectors[zone] - 1)
        rows.append("".join("#" if cov.counts[i] else "." for i in index))
    return rows


def panel(title: str, rows: list[tuple[str, str]], cov: Coverage | None) -> Panel:
    """A live panel: labelled ``rows`` of text, then the coverage map of ``cov`` when there is one."""
    table = Table.grid(padding=(0, 2))
    table.add_column(justify="right", style="bold")
    table.add_column()
    for label, text in rows:
        table.add_row(label, text)
    parts: list[Table | Text] = [table]
    if cov is not None:
        parts.append(
            Text(
                "\nfield directions in the magnetometer's axes (rows: +z at top to -z; columns: "
                "longitude from +x via +y)\n"
                "# covered  . still empty\n" + "\n".join(coverage_map(cov)),
                style="cyan",
            )
        )
    return Panel(Group(*parts), title=title)


def coverage_rows(tracker: CoverageTracker, coverage_pct: float | None, hint: str | None) -> list[tuple[str, str]]:
    """The coverage and turn-hint rows shared by ``acquire`` and ``board-fit``."""
    cov = "-" if coverage_pct is None else f"{coverage_pct:.0f} % of {tracker.cells.n_cells} cells"
    return [("coverage", cov), ("next", hint or "keep turning")]


def render(recorder: Recorder) -> Panel:
    """The panel for the recorder's current state."""
    s, c = recorder.status, recorder.decoder.counts
    elapsed = recorder.clock() - s.started
    saved = f"  -> {recorder.sink.path}" if recorder.sink is not None else ""  # None: counted, not written
    rows = [
        ("port", f"{s.port}  ({recorder.decoder.format or 'recognising format...'})"),
        ("recorded", f"{s.recorded} samples in {elapsed:.0f} s, {s.rate_hz:.1f} Hz{saved}"),
        ("lost", f"corrupt lines {c.corrupt}, missing samples {c.missing}, garbage bytes {c.garbage_bytes}"),
        *coverage_rows(recorder.tracker, s.coverage_pct, s.hint),
    ]
    if s.message:
        rows.append(("note", s.message))
    last = recorder.tracker.last
    return panel("ironcal acquire (Ctrl-C to stop)", rows, None if last is None else last[0])
