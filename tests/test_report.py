"""The report: each figure holds the data it claims (checked in the figure objects), the summary, the
folder it writes, and `ironcal report`. Recordings come from the simulator; the calibrations are the
simulated truth (so what the figures must show is known exactly) or a real fit."""

import base64
import json
from html.parser import HTMLParser

import numpy as np
import pytest

from ironcal import calibrate
from ironcal.calibration import Calibration
from ironcal.coverage import coverage, sphere_cells
from ironcal.errors import InputError
from ironcal.heading import tilt_compensated
from ironcal.recording import write_recording
from ironcal.report import build_report, render_html, write_report
from ironcal.report.build import used_by_fit
from ironcal.report.figures import MAX_SCATTER_3D, subsample
from ironcal.report.output import _checks_section, _static_section
from ironcal.sim import Motion, paper_sensor, random_sensor, simulate


def truth_calibration(truth, **extra) -> Calibration:
    """The simulated sensor's true calibration as a Calibration (uT in, uT out)."""
    return Calibration(
        offset=truth.offset_uT,
        matrix=truth.matrix,
        field_norm=truth.field_norm_uT,
        input_units="uT",
        output_units="uT",
        method="truth",
        n_samples=truth.n_samples,
        residuals={},
        extra={"field": {"source": "simulation"}, **extra},
    )


@pytest.fixture(scope="module")
def full():
    rec, truth = simulate(
        random_sensor(np.random.default_rng(1)), Motion("sphere"), n_samples=4000, seed=1, outliers=0.02
    )
    cal = truth_calibration(truth, outliers={"indices": truth.outlier_indices.tolist()})
    return rec, truth, cal, build_report(rec, cal, truth=truth)


@pytest.fixture(scope="module")
def still():
    rec, _ = simulate(paper_sensor(), Motion("static"), n_samples=5000, seed=2)
    return rec


def figures(report) -> dict:
    return {name: fig for name, _, fig in report.figures}


def scatter_points(ax, label_start: str) -> np.ndarray:
    """The (k, 3) points of the 3-D scatter whose legend label starts with ``label_start``."""
    for c in ax.collections:
        if c.get_label().startswith(label_start):
            return np.column_stack(c._offsets3d)
    raise AssertionError(f"no scatter labelled {label_start!r}: {[c.get_label() for c in ax.collections]}")


def test_every_figure_is_present(full):
    _, _, _, report = full
    assert list(figures(report)) == [
        "ellipsoid",
        "sphere",
        "norm_histogram",
        "time_series",
        "coverage",
        "residual_map",
        "heading",
    ]
    assert [f["name"] for f in report.summary["figures"]] == list(figures(report))


def test_ellipsoid_figure_draws_the_fitted_ellipsoid_and_the_samples(full):
    rec, truth, cal, report = full
    ax = figures(report)["ellipsoid"].axes[0]
    wire = next(c for c in ax.collections if c.get_label() == "fitted ellipsoid")
    v = np.concatenate(wire._segments3d) - cal.offset
    a = cal.matrix.T @ cal.matrix / cal.field_norm**2  # (v - c)^T A (v - c) = 1
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", v, a, v), 1.0, rtol=1e-9)
    samples = scatter_points(ax, "samples")
    np.testing.assert_allclose(samples, rec.mag[subsample(len(rec), MAX_SCATTER_3D)])
    assert "3000 of 4000" in ax.figure.get_suptitle()  # the subsample is said
    for label in (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()):
        assert "[uT]" in label


def test_horizontal_calibration_draws_its_ellipse_not_an_ellipsoid():
    """A level turn determines no vertical scale: the figure draws the fitted ellipse, F M^-1 (cos t, sin t, 0)."""
    rec, truth = simulate(paper_sensor(), Motion("planar"), n_samples=1500, seed=9)
    cal = truth_calibration(truth, horizontal_only=True)
    report = build_report(rec, cal)
    ax = figures(report)["ellipsoid"].axes[0]
    assert not [c for c in ax.collections if c.get_label().startswith("fitted")]  # no wireframe
    (line,) = [ln for ln in ax.lines if ln.get_label() == "fitted ellipse"]
    calibrated = (np.column_stack(line.get_data_3d()) - cal.offset) @ cal.matrix.T
    np.testing.assert_allclose(calibrated[:, 2], 0.0, atol=1e-9 * cal.field_norm)
    np.testing.assert_allclose(np.linalg.norm(calibrated, axis=1), cal.field_norm, rtol=1e-12)
    assert "ellipse" in ax.figure.get_suptitle() and "no vertical scale" in report.figures[0][1]


def test_outliers_listed_by_the_calibration_are_marked(full):
    rec, truth, cal, report = full
    for name in ("ellipsoid", "sphere"):
        marked = scatter_points(figures(report)[name].axes[0], "outliers")
        expected = rec.mag[truth.outlier_indices]
        if name == "sphere":
            expected = cal.apply(expected)
        np.testing.assert_allclose(marked, expected)
    assert report.summary["flagged"] == {"outliers (listed by the calibration)": len(truth.outlier_indices)}
    other = truth_calibration(truth, outliers=truth.outlier_indices.tolist(), source={"n_rows": len(rec) + 5})
    elsewhere = build_report(rec, other)  # fitted to another recording: its rows say nothing about this one
    assert elsewhere.summary["flagged"] == {}
    assert any("not marked" in n for n in elsewhere.summary["notes"])


def test_sphere_figure_has_radius_f(full):
    _, truth, cal, report = full
    ax = figures(report)["sphere"].axes[0]
    wire = next(c for c in ax.collections if c.get_label().startswith("sphere"))
    np.testing.assert_allclose(np.linalg.norm(np.concatenate(wire._segments3d), axis=1), truth.field_norm_uT)
    assert f"{truth.field_norm_uT:.4g} uT" in ax.figure.get_suptitle()


def test_time_series_plots_every_sample_before_and_after(full):
    rec, _, cal, report = full
    axs = figures(report)["time_series"].axes
    assert len(axs) == 6
    calibrated = cal.apply(rec.mag)
    for i in range(3):
        before, after = axs[2 * i].lines[0], axs[2 * i + 1].lines[0]
        np.testing.assert_allclose(before.get_xdata(), rec.t - rec.t[0])
        np.testing.assert_allclose(before.get_ydata(), rec.mag[:, i])
        np.testing.assert_allclose(after.get_ydata(), calibrated[:, i])
        assert "[uT]" in axs[2 * i].get_ylabel() and "xyz"[i] in axs[2 * i].get_ylabel()
    assert axs[-1].get_xlabel() == "time [s]"


def test_histogram_counts_every_sample_and_marks_f(full):
    rec, truth, cal, report = full
    before, after = figures(report)["norm_histogram"].axes
    for ax, data in ((before, rec.mag), (after, cal.apply(rec.mag))):
        norm = np.linalg.norm(data, axis=1)
        lo, hi = ax.patches[0].get_x(), ax.patches[-1].get_x() + ax.patches[-1].get_width()
        inside = np.sum((norm >= lo) & (norm <= hi))
        assert sum(p.get_height() for p in ax.patches) == inside >= 0.98 * len(rec)
        beyond = len(rec) - inside
        assert (f"{beyond} samples beyond" in ax.get_legend().get_texts()[0].get_text()) == (beyond > 0)
    f_line = after.lines[0]
    assert f_line.get_xdata()[0] == pytest.approx(truth.field_norm_uT)
    assert before.get_xlabel() == "|B| raw [uT]" and after.get_xlabel() == "|B| calibrated [uT]"
    heights = np.array([p.get_height() for p in after.patches])
    lefts = np.array([p.get_x() for p in after.patches])
    mode = lefts[np.argmax(heights)]
    assert abs(mode - truth.field_norm_uT) < 1.0  # the calibrated peak sits at F


def _cells_in_figure(fig) -> dict:
    return {p.ironcal_cell: p.ironcal_count for p in fig.axes[0].patches if hasattr(p, "ironcal_cell")}


def test_coverage_figure_counts_samples_per_equal_area_cell(full):
    rec, _, cal, report = full
    cells = _cells_in_figure(figures(report)["coverage"])
    used = used_by_fit(rec, cal, np.ones(len(rec), bool))  # the samples the fit used: its outliers left out
    expected = coverage(cal.apply(rec.mag)[used], sphere_cells())
    assert len(cells) == expected.cells.n_cells
    assert [cells[i] for i in range(len(cells))] == expected.counts.tolist()
    assert sum(cells.values()) == len(rec) - len(cal.extra.get("outliers", {}).get("indices", []))
    assert report.summary["coverage"]["fraction"] == pytest.approx(expected.fraction)


def test_partial_recording_shows_empty_cells():
    rec, truth = simulate(paper_sensor(), Motion("tilt", tilt_deg=20.0), n_samples=3000, seed=3)
    report = build_report(rec, truth_calibration(truth), truth=truth)
    fig = figures(report)["coverage"]
    cells = _cells_in_figure(fig)
    empty = [i for i, c in cells.items() if c == 0]
    assert report.summary["coverage"]["empty_cells"] == len(empty) > 20
    assert report.summary["coverage"]["fraction"] < 0.75
    hatched = {p.ironcal_cell for p in fig.axes[0].patches if hasattr(p, "ironcal_cell") and p.get_hatch()}
    assert hatched == set(empty)
    assert f"{len(cells) - len(empty)} of {len(cells)}" in fig.axes[0].get_title()


def test_residual_map_colours_are_the_residuals(full):
    rec, _, cal, report = full
    ax = figures(report)["residual_map"].axes[0]
    calibrated = cal.apply(rec.mag)
    np.testing.assert_allclose(ax.collections[0].get_array(), np.linalg.norm(calibrated, axis=1) - cal.field_norm)
    assert "[uT]" in figures(report)["residual_map"].axes[1].get_xlabel()  # the colour bar, below the map


def test_heading_figure_compares_with_the_truth(full):
    rec, truth, cal, report = full
    fig = figures(report)["heading"]
    raw_ax, cal_ax = fig.axes
    for ax in fig.axes:
        assert ax.get_ylabel() == "heading error [deg]"
    calibrated_error = cal_ax.collections[0].get_offsets()[:, 1]
    clean = np.setdiff1d(np.arange(len(rec)), truth.outlier_indices)
    assert np.sqrt(np.mean(calibrated_error[clean] ** 2)) < 2.0  # the true calibration: noise only
    assert np.sqrt(np.mean(raw_ax.collections[0].get_offsets()[:, 1] ** 2)) > 5.0
    h = report.summary["dynamic"]["heading"]
    assert h["error_rms_deg"]["after"] < h["error_rms_deg"]["before"]


def test_no_accelerometer_no_heading_figure(full):
    rec, truth, cal, _ = full
    from ironcal.recording import Recording

    mag_only = Recording(mag=rec.mag, mag_units="uT", t=rec.t)
    report = build_report(mag_only, cal)
    assert "heading" not in figures(report)
    without_truth = figures(build_report(rec, cal))["heading"].axes
    assert len(without_truth) == 1 and without_truth[0].get_ylabel() == "heading change [deg]"
    np.testing.assert_allclose(
        without_truth[0].collections[0].get_offsets()[:, 0],
        tilt_compensated(cal.apply(rec.mag), rec.accel).magnetic_deg,
    )  # against the calibrated heading
    assert report.summary["dynamic"]["heading"] is None
    assert any("no accelerometer" in n for n in report.summary["notes"])


def test_static_recording_adds_time_series_and_allan_deviation(full, still):
    rec, truth, cal, _ = full
    report = build_report(rec, cal, static=still)
    figs = figures(report)
    assert {"static_time_series", "allan"} <= set(figs)
    static = report.summary["static"]
    allan = figs["allan"].axes[0]
    assert allan.get_xscale() == "log" and allan.get_yscale() == "log"
    assert allan.get_xlabel() == "averaging time τ [s]" and "[uT]" in allan.get_ylabel()
    for axis, line in zip("xyz", allan.lines[0::3]):
        curve = static["noise_calibrated"]["axes"][axis]["allan"]
        np.testing.assert_allclose(line.get_xdata(), curve["tau_s"])
        np.testing.assert_allclose(line.get_ydata(), curve["adev"])
    raw = static["noise_raw"]
    assert raw["step"] == pytest.approx([0.15] * 3)
    assert raw["axes"]["x"]["std"] == pytest.approx(0.4, rel=0.05)
    assert raw["axes"]["x"]["std_lsb"] == pytest.approx(0.4 / 0.15, rel=0.05)
    rf = static["recommended_filter"]
    assert rf["measured_std_after"] < rf["measured_std_before"]
    assert static["analysis"]["heading"]["std_deg"]["after"] < 5.0
    axs = figs["static_time_series"].axes
    np.testing.assert_allclose(axs[0].lines[0].get_ydata(), still.mag[:, 0])
    np.testing.assert_allclose(axs[1].lines[0].get_ydata(), cal.apply(still.mag)[:, 0])
    filtered = axs[1].lines[1].get_ydata()  # the recommended low-pass, drawn over the calibrated samples
    assert filtered.std() == pytest.approx(rf["measured_std_after"][0])
    assert "low-pass 5 Hz" in axs[1].lines[1].get_label()


def test_figure_text_stays_readable_across_a_phone(full, still):
    """Each figure is drawn WIDTH_IN wide and shown across the page's column, about 380 CSS px on a
    412 px phone: every piece of text must then be at least 7.5 px high (7.1 pt)."""
    from matplotlib.text import Text

    from ironcal.report.figures import WIDTH_IN

    rec, truth, cal, _ = full
    for name, _, fig in build_report(rec, cal, static=still, truth=truth).figures:
        assert fig.get_figwidth() == pytest.approx(WIDTH_IN), name
        fig.canvas.draw()
        texts = [t for t in fig.findobj(Text) if t.get_text().strip() and t.get_visible()]
        assert texts, name
        smallest = min(t.get_fontsize() for t in texts)
        assert smallest / 72 * 380 / WIDTH_IN >= 7.5, f"{name}: {smallest} pt text"


def test_every_axis_label_states_its_unit(full, still):
    rec, truth, cal, _ = full
    for name, _, fig in build_report(rec, cal, static=still, truth=truth).figures:
        labels = [
            label for ax in fig.axes for label in (ax.get_xlabel(), ax.get_ylabel(), getattr(ax, "get_zlabel", str)())
        ]
        labelled = [label for label in labels if label]
        assert labelled, name
        for label in labelled:
            assert "[" in label and label.endswith("]"), f"{name}: {label!r} has no unit"


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.images, self.refs, self.text = [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        a = dict(attrs)
        if tag == "img":
            self.images.append(a["src"])
        for key in ("href", "src", "action"):
            if key in a and tag != "img":
                self.refs.append(a[key])

    def handle_data(self, data):
        self.text.append(data)


def test_html_is_self_contained_and_shows_checks(full):
    rec, truth, cal, _ = full
    cal = truth_calibration(
        truth,
        quality=[
            {"check": "coverage", "value": 0.95, "threshold": 0.5, "unit": "fraction", "passed": True},
            {"check": "outliers", "value": 0.07, "threshold": 0.05, "unit": "fraction", "passed": False},
        ],
        warnings=["the vertical axis scale is barely constrained"],
        uncertainty={"heading_rms_deg": 0.31},
    )
    html = render_html(build_report(rec, cal, truth=truth))
    page = _Page()
    page.feed(html)
    assert "script" not in page.tags and "link" not in page.tags and page.refs == []
    assert len(page.images) == 7
    for src in page.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    text = " ".join(page.text)
    for expected in (
        "the vertical axis scale is barely constrained",
        "coverage",
        "outliers",
        "FAIL",
        "pass",
        "heading_rms_deg",
        "0.31",
        "Quality checks",
        "Uncertainty",
    ):
        assert expected in text
    assert '<meta name=viewport content="width=device-width' in html
    with_units = _checks_section(
        truth_calibration(truth, uncertainty={"field_rms": 0.125, "field_rms_units": "uT"}).to_dict()
    )
    assert "<td class=l>field_rms</td><td class=l>0.125 uT</td>" in with_units and "field_rms_units" not in with_units
    other = truth_calibration(truth, quality={"condition": {"value": 12.5, "passed": True}})
    assert "condition.value" in _checks_section(other.to_dict())  # any other shape: flattened rows


def test_write_report_folder(tmp_path, still):
    rec, truth = simulate(paper_sensor(), Motion("sphere"), n_samples=600, seed=6)
    cal = truth_calibration(truth)
    out = tmp_path / "report"
    index = write_report(rec, cal, out, static=still, truth=truth)
    assert index == out / "index.html"
    summary = json.loads((out / "summary.json").read_text())
    names = [f["file"] for f in summary["figures"]]
    assert sorted(names + ["index.html", "summary.json"]) == sorted(p.name for p in out.iterdir())
    for name in names:
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(Exception, match="not empty"):
        write_report(rec, cal, out)
    (out / "stale.txt").write_text("old")
    write_report(rec, cal, out, force=True)
    assert not (out / "stale.txt").exists() and not (out / "allan.png").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left
    empty = tmp_path / "empty"
    empty.mkdir()
    write_report(rec, cal, empty)  # an existing empty folder is fine
    (tmp_path / "afile").write_text("x")
    with pytest.raises(Exception, match="is a file"):
        write_report(rec, cal, tmp_path / "afile")
    with pytest.raises(Exception, match="does not exist"):
        write_report(rec, cal, tmp_path / "no" / "such" / "report")


def test_report_command(tmp_path, run_cli):
    rec, truth = simulate(paper_sensor(), Motion("hand"), n_samples=1500, seed=4)
    still, _ = simulate(paper_sensor(), Motion("static"), n_samples=1000, seed=5)
    write_recording(tmp_path / "session.csv", rec)
    write_recording(tmp_path / "still.csv", still)
    cal = calibrate(rec, method="paper", field_ut=truth.field_norm_uT)
    cal.save(tmp_path / "cal.json")
    r = run_cli(
        "report",
        tmp_path / "cal.json",
        tmp_path / "session.csv",
        "--static",
        tmp_path / "still.csv",
        "-o",
        tmp_path / "rep",
    )
    assert r.code == 0, r.err
    assert "9 figures" in r.out
    assert f"{cal.residuals['after']['spread_percent']:.3f} % after" in r.out
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert summary["dynamic"]["norm"]["after"]["spread_percent"] == pytest.approx(
        cal.residuals["after"]["spread_percent"], rel=1e-6
    )
    again = run_cli("report", tmp_path / "cal.json", tmp_path / "session.csv", "-o", tmp_path / "rep")
    assert again.code == 2 and "not empty" in again.err and "--force" in again.err
    (tmp_path / "rep" / "copy.csv").write_text((tmp_path / "session.csv").read_text())
    inside = run_cli("report", tmp_path / "cal.json", tmp_path / "rep" / "copy.csv", "-o", tmp_path / "rep", "--force")
    assert inside.code == 2 and "holds an input file" in inside.err
    missing = run_cli("report", tmp_path / "nope.json", tmp_path / "session.csv", "-o", tmp_path / "r2")
    assert missing.code == 2 and "calibration file not found" in missing.err
    from ironcal.recording import Recording

    write_recording(tmp_path / "untimed.csv", Recording(mag=still.mag, mag_units="uT"))
    untimed = run_cli(
        "report",
        tmp_path / "cal.json",
        tmp_path / "session.csv",
        "--static",
        tmp_path / "untimed.csv",
        "-o",
        tmp_path / "r3",
    )
    assert untimed.code == 2 and "no time column" in untimed.err and "--rate" in untimed.err
    assert not (tmp_path / "r3").exists()


def test_session_times_that_do_not_increase_are_a_note_not_an_error(full):
    rec, truth, cal, _ = full
    from ironcal.recording import Recording

    t = rec.t.copy()
    t[10] = t[9]
    report = build_report(Recording(mag=rec.mag, mag_units="uT", t=t, accel=rec.accel), cal)
    assert report.summary["recording"]["rate_hz"] is None
    assert any("time does not increase" in n for n in report.summary["notes"])


def test_slow_still_recording_gets_no_filter_and_a_short_one_an_error(full):
    rec, truth, cal, _ = full
    slow, _ = simulate(paper_sensor(), Motion("static"), n_samples=400, rate_hz=8.0, seed=7)  # AK8963 mode 1
    report = build_report(rec, cal, static=slow)
    rf = report.summary["static"]["recommended_filter"]
    assert rf["cutoff_hz"] is None and "Nyquist" in rf["reason"]
    assert len(figures(report)["static_time_series"].axes[1].lines) == 1  # no filtered line
    assert "Recommended filter: none" in _static_section(report.summary["static"])
    hand, _ = simulate(paper_sensor(), Motion("hand"), n_samples=2000, seed=9)
    moving = build_report(rec, cal, static=hand).summary["static"]  # a recording in motion given as still
    assert "does not look still" in _static_section(moving)
    assert "does not look still" not in _static_section(report.summary["static"])
    short, _ = simulate(paper_sensor(), Motion("static"), n_samples=10, seed=8)
    with pytest.raises(InputError, match="10 samples are too few for the static analysis"):
        build_report(rec, cal, static=short)


def test_report_refuses_mismatched_units(tmp_path, full):
    rec, truth, cal, _ = full
    from ironcal.recording import Recording

    counts = Recording(mag=rec.mag / 0.15, mag_units="counts")
    with pytest.raises(Exception, match="calibration expects uT"):
        build_report(counts, cal)
    gauss = Recording(mag=rec.mag / 100.0, mag_units="G", t=rec.t)  # a physical unit converts
    in_gauss = build_report(gauss, cal).summary["dynamic"]["norm"]["after"]
    in_ut = build_report(Recording(mag=rec.mag, mag_units="uT", t=rec.t), cal).summary["dynamic"]["norm"]["after"]
    assert in_gauss["mean"] == pytest.approx(in_ut["mean"], rel=1e-12)


def test_report_on_real_recordings_of_one_sensor(real_data):
    """HMC5883L full-sphere session and its 10-minute still recording (SOURCES.md item 8), in G."""
    from ironcal.recording import read_recording

    session = read_recording(real_data / "hmc5883l_sunsided_fullsphere_mag.csv")
    still = read_recording(real_data / "hmc5883l_sunsided_static10min_mag.csv")
    cal = calibrate(session, method="paper")
    report = build_report(session, cal, static=still)
    assert len(report.figures) == 8  # no accelerometer in these files: no heading figure
    static = report.summary["static"]
    assert static["noise_raw"]["units"] == "G"
    assert static["noise_raw"]["step"] == pytest.approx([1 / 1090] * 3, rel=1e-4)
    for axis in "xyz":
        assert 1.0 < static["noise_raw"]["axes"][axis]["std_lsb"] < 2.5
    assert report.summary["coverage"]["fraction"] > 0.8
    assert report.summary["dynamic"]["norm"]["after"]["spread_percent"] < 1.0
    page = _static_section(static)
    assert "raw std [µT]" in page and f"{static['noise_raw']['axes']['x']['std'] * 100:.4g}" in page


def test_overflowed_samples_are_marked_and_left_out_of_the_numbers(full):
    rec, truth, cal, _ = full
    from ironcal.recording import Recording

    overflow = np.zeros(len(rec), bool)
    overflow[::100] = True
    flagged = Recording(mag=rec.mag, mag_units="uT", t=rec.t, accel=rec.accel, overflow=overflow)
    report = build_report(flagged, truth_calibration(truth))
    assert report.summary["flagged"] == {"overflow (HOFL, not used)": int(overflow.sum())}
    marked = scatter_points(figures(report)["ellipsoid"].axes[0], "overflow")
    np.testing.assert_allclose(marked, rec.mag[overflow])
    before = figures(report)["norm_histogram"].axes[0]
    assert sum(p.get_height() for p in before.patches) <= len(rec) - overflow.sum()
    assert sum(_cells_in_figure(figures(report)["coverage"]).values()) == len(rec) - overflow.sum()
    assert report.summary["dynamic"]["norm"]["before"] == pytest.approx(
        build_report(Recording(mag=rec.mag[~overflow], mag_units="uT"), truth_calibration(truth)).summary["dynamic"][
            "norm"
        ]["before"]
    )


def test_a_magnetometer_that_read_zero_throughout_is_refused_with_the_reason(tmp_path, run_cli):
    rec, cal = tmp_path / "rec.csv", tmp_path / "cal.json"
    assert run_cli("simulate", "--preset", "paper", "--samples", "300", "--seed", "4", "-o", rec).code == 0
    assert run_cli("fit", rec, "--method", "paper", "-o", cal).code == 0
    lines = rec.read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    names = lines[header].split(",")
    for i in range(header + 1, len(lines)):  # a chip that never answered: every reading 0
        cells = lines[i].split(",")
        for axis in ("mx", "my", "mz"):
            cells[names.index(axis)] = "0"
        lines[i] = ",".join(cells)
    rec.write_text("\n".join(lines) + "\n")
    r = run_cli("report", cal, rec, "-o", tmp_path / "out")
    assert r.code == 2 and "reads zero on all three axes" in r.err and "check the wiring" in r.err, r.err
    assert not (tmp_path / "out").exists()
