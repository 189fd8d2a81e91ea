"""Whole processes as a user runs them: CPU time, wall time and peak memory, compared side by side.

    .venv/bin/python bench/whole_process.py [--repeat 3] [--data DIR] [--only NAME ...]

Every case is a separate process started from this script (``ironcal`` as installed in the venv, the
C baseline built here with the system ``gcc``), timed by ``os.wait4``: CPU = user + system time of
the process and its children, peak memory = its ``ru_maxrss``. (A child's ``ru_maxrss`` starts from the
memory of the process that forked it, so this script imports no numpy and makes its data in a
subprocess: it stays at about 10 MB, below every process it measures.) The machine is shared, so each round
runs every case once, one after the other, and the figures are the medians over ``--repeat`` rounds;
the targets are ratios to a reference measured in the same rounds (issue 14):

- ``ironcal --help``, ``--version``, ``fit --help``: CPU at most 2× ``python -c "import numpy"``;
- ``ironcal fit`` of 7 000 simulated rows (default method): under 0.6 s wall, shown beside
  ``python -c "import numpy, scipy.linalg, scipy.optimize"``;
- ``ironcal fit --method paper`` of 10⁶ rows: CPU at most 1.5× the C baseline (``bench/c_baseline``:
  fscanf, the 10×10 scatter of the paper's design rows, the normal equations), peak memory at most
  ``import numpy``'s plus the input array (N × 3 × 8 bytes) plus 40 MB;
- ``ironcal fit`` (auto) of 10⁶ rows: CPU at most 4× the C baseline, peak memory under 250 MB;
- ``ironcal apply`` and ``ironcal heading`` of 10⁶ rows: reading + writing at least 10⁶ rows per CPU
  second. Measured as processes that read each command's input with ironcal's reader and write a table
  of its output's shape with ironcal's writer (``apply``: 3 columns ``%.9g``; ``heading``: 5 columns
  ``%.6f``), start-up included; and the whole ``ironcal apply`` process is held to the same rate. The
  whole ``ironcal heading`` process (its roll, pitch, heading and dip, four arctangents a sample, and its
  checks) is shown beside them, with no target of its own;
- ``ironcal report`` of 10⁶ rows: under 10 s CPU.

Before measuring, the script compiles ironcal's bytecode (``compileall``), as ``pip install`` does for
an installed package: an editable install run with ``PYTHONDONTWRITEBYTECODE`` set (as on the project's
machine) would otherwise recompile every ironcal module in every process, about 0.1–0.2 s of CPU that
no user pays. The children get ``OPENBLAS_NUM_THREADS`` etc. as this script has them (ironcal's own
default is one BLAS thread, :mod:`ironcal.blas_threads`).

The data (made once in ``--data``, default a folder under the system's temporary directory): the
paper's simulated AK8963 (``ironcal simulate --preset paper --seed 1``): 7 000 rows as ``simulate``
writes them (13 columns with the accelerometer), and 10⁶ rows as ``mx,my,mz`` (3 columns, 22 MB) and
as ``mx..az`` (6 columns, for ``heading`` and ``report``).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

BENCH = Path(__file__).resolve().parent
VENV_BIN = Path(sys.executable).parent
IRONCAL = str(VENV_BIN / "ironcal")
PYTHON = sys.executable
N_LARGE = 1_000_000


@dataclass
class Run:
    """One process: wall and CPU seconds, peak resident memory in MB."""

    wall: float
    cpu: float
    rss_mb: float


def run(argv: list[str]) -> Run:
    """Run ``argv`` to completion with output discarded; its rusage from ``os.wait4``."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if proc.returncode not in (0,):
        raise RuntimeError(f"{' '.join(argv)} exited with {proc.returncode}: {err[-2000:]}")
    return Run(wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024)


def build_c_baseline(out_dir: Path) -> str:
    """Compile bench/c_baseline/paper_fit.c with the system gcc (-O2); returns the executable's path."""
    exe = out_dir / "paper_fit"
    src = BENCH / "c_baseline" / "paper_fit.c"
    subprocess.run(["gcc", "-O2", "-Wall", "-Wextra", "-o", str(exe), str(src), "-lm"], check=True)
    return str(exe)


_MAKE_LARGE = """
import sys
from ironcal.recording import Recording, write_recording
from ironcal.sim import paper_sensor, simulate
rec, _ = simulate(paper_sensor(), "sphere", int(sys.argv[3]), seed=1)
write_recording(sys.argv[1], Recording(mag=rec.mag, mag_units="uT", source="simulated"), force=True)
write_recording(sys.argv[2], Recording(mag=rec.mag, mag_units="uT", accel=rec.accel, source="simulated"), force=True)
"""


_COMPILE = "import compileall, os, ironcal; compileall.compile_dir(os.path.dirname(ironcal.__file__), quiet=1)"


def compile_bytecode() -> None:
    """Write the ``__pycache__`` of the ironcal package, as an installation would."""
    subprocess.run([PYTHON, "-c", _COMPILE], check=True)


def make_data(data: Path) -> dict[str, Path]:
    """The recordings of the module docstring, made once (seed 1) and reused."""
    data.mkdir(parents=True, exist_ok=True)
    files = {
        "sim7k": data / "sim7k.csv",
        "mag1m": data / "mag1m.csv",
        "nine1m": data / "imu1m.csv",
        "cal": data / "cal.json",
    }
    if not files["sim7k"].exists():
        subprocess.run(
            [IRONCAL, "simulate", "--preset", "paper", "--samples", "7000", "--seed", "1", "-o", str(files["sim7k"])],
            check=True,
            stdout=subprocess.DEVNULL,
        )
    if not files["mag1m"].exists() or not files["nine1m"].exists():
        subprocess.run([PYTHON, "-c", _MAKE_LARGE, str(files["mag1m"]), str(files["nine1m"]), str(N_LARGE)], check=True)
    if not files["cal"].exists():
        subprocess.run(
            [IRONCAL, "fit", str(files["sim7k"]), "--method", "paper", "--field", "40.4", "-o", str(files["cal"])],
            check=True,
            stdout=subprocess.DEVNULL,
        )
    return files


# Reading + writing alone, as a process run as ironcal's commands run (one BLAS thread, freed memory kept
# once the input is to be read): the command's input read by ironcal, a table of its output's shape written
# by ironcal (argv: input, output, columns kept, format).
_READ_WRITE = """
import sys
from ironcal import allocator, blas_threads
blas_threads.limit()
allocator.keep_freed_memory()
from ironcal.csv_write import write_columns
from ironcal.recording import read_recording
rec = read_recording(sys.argv[1])
columns = [rec.mag[:, 0], rec.mag[:, 1], rec.mag[:, 2]] + ([] if rec.accel is None else [rec.accel[:, 0], rec.accel[:, 1]])
with open(sys.argv[2], "w") as f:
    write_columns(f, columns[: int(sys.argv[3])], fmt=sys.argv[4])
"""


def cases(files: dict[str, Path], c_exe: str, out: Path) -> dict[str, list[str]]:
    """Name → argv of every process measured."""
    f = {k: str(v) for k, v in files.items()}
    return {
        "python -c 'import numpy'": [PYTHON, "-c", "import numpy"],
        "ironcal --help": [IRONCAL, "--help"],
        "ironcal --version": [IRONCAL, "--version"],
        "ironcal fit --help": [IRONCAL, "fit", "--help"],
        "python -c 'import numpy, scipy.linalg, scipy.optimize'": [
            PYTHON,
            "-c",
            "import numpy, scipy.linalg, scipy.optimize",
        ],
        "ironcal fit 7k (auto)": [IRONCAL, "fit", f["sim7k"], "-o", str(out / "fit7k.json"), "--force"],
        "C baseline 1M": [c_exe, f["mag1m"]],
        "ironcal fit 1M --method paper": [
            IRONCAL,
            "fit",
            f["mag1m"],
            "--method",
            "paper",
            "-o",
            str(out / "paper1m.json"),
            "--force",
        ],
        "ironcal fit 1M (auto)": [IRONCAL, "fit", f["mag1m"], "-o", str(out / "auto1m.json"), "--force"],
        "apply's reading + writing 1M": [PYTHON, "-c", _READ_WRITE, f["mag1m"], str(out / "rw3.csv"), "3", "%.9g"],
        "heading's reading + writing 1M": [PYTHON, "-c", _READ_WRITE, f["nine1m"], str(out / "rw5.csv"), "5", "%.6f"],
        "ironcal apply 1M": [IRONCAL, "apply", f["cal"], f["mag1m"], "-o", str(out / "applied.csv"), "--force"],
        "ironcal heading 1M": [
            IRONCAL,
            "heading",
            f["cal"],
            f["nine1m"],
            "--declination",
            "0",
            "-o",
            str(out / "heading.csv"),
            "--force",
        ],
        "ironcal report 1M": [IRONCAL, "report", f["cal"], f["nine1m"], "-o", str(out / "report"), "--force"],
    }


def median_runs(runs: list[Run]) -> Run:
    return Run(*(statistics.median(getattr(r, k) for r in runs) for k in ("wall", "cpu", "rss_mb")))


def verdicts(m: dict[str, Run]) -> list[str]:
    """The targets of the module docstring, each with its figure and PASS/FAIL."""
    out = []

    def check(ok: bool, text: str) -> None:
        out.append(f"- {'PASS' if ok else 'FAIL'}: {text}")

    numpy_cpu = m["python -c 'import numpy'"].cpu
    for name in ("ironcal --help", "ironcal --version", "ironcal fit --help"):
        if name in m:
            ratio = m[name].cpu / numpy_cpu
            check(ratio <= 2.0, f"`{name}` CPU {m[name].cpu:.2f} s = {ratio:.1f}× `import numpy` (target ≤ 2×)")
    if "ironcal fit 7k (auto)" in m:
        w = m["ironcal fit 7k (auto)"].wall
        check(w < 0.6, f"`ironcal fit` 7 000 rows: {w:.2f} s wall (target < 0.6 s)")
    c = m.get("C baseline 1M")
    input_mb = N_LARGE * 3 * 8 / 1e6
    if c and "ironcal fit 1M --method paper" in m:
        p = m["ironcal fit 1M --method paper"]
        limit = m["python -c 'import numpy'"].rss_mb + input_mb + 40
        check(p.cpu <= 1.5 * c.cpu, f"`fit --method paper` 10⁶ rows: CPU {p.cpu / c.cpu:.2f}× the C baseline (≤ 1.5×)")
        check(p.rss_mb <= limit, f"`fit --method paper` 10⁶ rows: peak {p.rss_mb:.0f} MB (≤ {limit:.0f} MB)")
    if c and "ironcal fit 1M (auto)" in m:
        a = m["ironcal fit 1M (auto)"]
        check(a.cpu <= 4 * c.cpu, f"`fit` (auto) 10⁶ rows: CPU {a.cpu / c.cpu:.2f}× the C baseline (≤ 4×)")
        check(a.rss_mb < 250, f"`fit` (auto) 10⁶ rows: peak {a.rss_mb:.0f} MB (< 250 MB)")
    for name in ("apply's reading + writing 1M", "heading's reading + writing 1M", "ironcal apply 1M"):
        if name in m:
            rate = N_LARGE / m[name].cpu
            what = name.removesuffix(" 1M")
            check(rate >= 1e6, f"{what} of 10⁶ rows, a whole process: {rate:,.0f} rows per CPU second (≥ 10⁶)")
    if "ironcal heading 1M" in m:
        rate = N_LARGE / m["ironcal heading 1M"].cpu
        out.append(f"- (no target) the whole `ironcal heading` of 10⁶ rows: {rate:,.0f} rows per CPU second")
    if "ironcal report 1M" in m:
        cpu = m["ironcal report 1M"].cpu
        check(cpu < 10, f"`ironcal report` 10⁶ rows: {cpu:.1f} s CPU (< 10 s)")
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="rounds; medians are reported (default 3)")
    parser.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "ironcal-whole-process")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="substrings of the case names to run")
    args = parser.parse_args(argv)
    files = make_data(args.data)
    compile_bytecode()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        c_exe = build_c_baseline(out)
        todo = cases(files, c_exe, out)
        if args.only:
            keep = {"python -c 'import numpy'", "C baseline 1M"}
            todo = {k: v for k, v in todo.items() if k in keep or any(s in k for s in args.only)}
        runs: dict[str, list[Run]] = {name: [] for name in todo}
        for _ in range(args.repeat):
            for name, cmd in todo.items():
                runs[name].append(run(cmd))
    m = {name: median_runs(r) for name, r in runs.items()}
    load = os.getloadavg()
    print(f"{time.strftime('%Y-%m-%d %H:%M %Z')}, medians of {args.repeat} rounds, load average {load[0]:.1f}")
    print()
    print("| process | wall (s) | CPU (s) | peak memory (MB) |")
    print("|---|---:|---:|---:|")
    for name, r in m.items():
        print(f"| `{name}` | {r.wall:.2f} | {r.cpu:.2f} | {r.rss_mb:.0f} |")
    print()
    print("\n".join(verdicts(m)))


if __name__ == "__main__":
    main()
