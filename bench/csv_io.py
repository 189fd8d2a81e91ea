"""CSV reading and writing of 10⁶ rows: ironcal's reader and writer beside the C-speed libraries.

    .venv/bin/python bench/csv_io.py [--data DIR] [--repeat 3]

Issue 14 asks ``ironcal apply`` and ``ironcal heading`` for reading + writing of 10⁶ rows per second
per core. This script measures, in one process and one run, what the reading and the writing alone cost
with ironcal's reader (:func:`ironcal.read_recording`) and writer (:func:`ironcal.csv_write.write_table`),
each with its compiled routines (``ironcal.csv_native``, the default where they are built) and with its
numpy paths (``ironcal.csv_native.LIBRARY`` set to None, as ``IRONCAL_PURE_PYTHON=1`` does), and with the
libraries one would reach for: ``numpy.loadtxt`` and ``numpy.savetxt``, pyarrow's CSV reader and
writer, and polars' when it is installed (not an ironcal dependency). CPU time is this process's (user +
system, every thread: pyarrow and polars read with several), best of ``--repeat``. The files are those of
``bench/whole_process.py`` (made there if absent): 10⁶ rows of ``mx,my,mz`` (``apply``'s input) and of
``mx..az`` (``heading``'s), written by ironcal as ``%.9g``. The writes are ``apply``'s output (3 columns,
``%.9g``) and ``heading``'s (5 columns, ``%.6f``); pyarrow writes the shortest text that reads back to the
same double (not ``%.9g``: more digits), polars ``%.6f`` with ``float_precision=6``.

Prints the markdown of docs/benchmarks.md.
"""

import argparse
import io
import os
import resource
import sys
import tempfile
from pathlib import Path

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from ironcal import csv_native, read_recording
from ironcal.csv_write import write_table
from whole_process import make_data


def cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def best(fn, repeat: int) -> float:
    """The least CPU time of ``repeat`` calls of ``fn``, s."""
    times = []
    for _ in range(repeat):
        start = cpu_s()
        fn()
        times.append(cpu_s() - start)
    return min(times)


def numpy_paths(fn):
    """``fn`` run with ironcal's numpy paths (its compiled routines switched off for the call)."""

    def run():
        library, csv_native.LIBRARY = csv_native.LIBRARY, None
        try:
            return fn()
        finally:
            csv_native.LIBRARY = library

    return run


def readers(path: Path, columns: list[str]) -> dict:
    """Name → a function reading ``path`` into an (N, K) float array."""
    out = {}
    if csv_native.LIBRARY is not None:
        out["ironcal.read_recording (compiled)"] = lambda: read_recording(path).mag
    out |= {
        "ironcal.read_recording (numpy)": numpy_paths(lambda: read_recording(path).mag),
        "numpy.loadtxt": lambda: np.loadtxt(path, delimiter=",", comments="#", skiprows=3),
    }
    try:
        import pyarrow as pa
        import pyarrow.csv as pc

        arrow_types = {c: pa.float64() for c in columns}
        out["pyarrow.csv.read_csv"] = lambda: np.column_stack(
            [
                c.to_numpy()
                for c in pc.read_csv(
                    path,
                    read_options=pc.ReadOptions(skip_rows=2),
                    convert_options=pc.ConvertOptions(column_types=arrow_types),
                ).columns
            ]
        )
    except ImportError:
        pass
    try:
        import polars as pl

        polars_types = {c: pl.Float64 for c in columns}
        out["polars.read_csv"] = lambda: pl.read_csv(path, comment_prefix="#", schema_overrides=polars_types).to_numpy()
    except ImportError:
        pass
    return out


def writers(table: np.ndarray, fmt: str, folder: Path) -> dict:
    """Name → a function writing ``table`` as CSV text to a file in ``folder``."""
    target = folder / "out.csv"

    def ours():
        with open(target, "w") as f:
            write_table(f, table, fmt=fmt)

    out = {}
    if csv_native.LIBRARY is not None:
        out["ironcal.csv_write.write_table (compiled)"] = ours
    out |= {
        "ironcal.csv_write.write_table (numpy)": numpy_paths(ours),
        "numpy.savetxt": lambda: np.savetxt(target, table, fmt=fmt, delimiter=","),
    }
    try:
        import pyarrow as pa
        import pyarrow.csv as pc

        out["pyarrow.csv.write_csv (shortest repr)"] = lambda: pc.write_csv(
            pa.table({f"c{k}": table[:, k] for k in range(table.shape[1])}), target
        )
    except ImportError:
        pass
    try:
        import polars as pl

        if fmt == "%.6f":
            out["polars.write_csv (float_precision=6)"] = lambda: pl.DataFrame(table).write_csv(
                target, float_precision=6
            )
    except ImportError:
        pass
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "ironcal-whole-process")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    files = make_data(args.data)
    rows = []
    cases = {
        "apply": (files["mag1m"], ["mx", "my", "mz"], 3, "%.9g"),
        "heading": (files["nine1m"], ["mx", "my", "mz", "ax", "ay", "az"], 5, "%.6f"),
    }
    totals = {}
    with tempfile.TemporaryDirectory() as tmp:
        for command, (path, columns, n_out, fmt) in cases.items():
            data = read_recording(path)
            n = len(data)
            table = np.column_stack([data.mag, data.accel][: 1 + (len(columns) > 3)])[:, :n_out] * 1.0001
            for name, fn in readers(path, columns).items():
                t = best(fn, args.repeat)
                rows.append((command, f"read {len(columns)} columns", name, t, n * len(columns)))
                if name.startswith("ironcal"):
                    totals[(command, name.split()[-1])] = t
            for name, fn in writers(table, fmt, Path(tmp)).items():
                t = best(fn, 1 if name == "numpy.savetxt" else args.repeat)
                rows.append((command, f"write {n_out} columns `{fmt}`", name, t, n * n_out))
                if name.startswith("ironcal"):
                    totals[(command, name.split()[-1])] += t
    out = io.StringIO()
    out.write("| command's I/O | step | implementation | CPU (s) | ns per value |\n|---|---|---|---:|---:|\n")
    for command, step, name, t, values in rows:
        out.write(f"| {command} | {step} | {name} | {t:.3f} | {1e9 * t / values:.0f} |\n")
    out.write("\n")
    for (command, paths), t in totals.items():
        out.write(
            f"- `{command}`, {paths.strip('()')}: ironcal's reading + writing of 10⁶ rows take {t:.2f} s of CPU: "
            f"{1e6 / t:,.0f} rows/s ({'PASS' if t <= 1.0 else 'FAIL'}: target ≥ 10⁶ rows/s per core).\n"
        )
    print(out.getvalue())


if __name__ == "__main__":
    main()
