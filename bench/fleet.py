"""Batch throughput: ``ironcal batch`` on 1 and 2 local workers against a shell loop of ``ironcal fit``.

    .venv/bin/python bench/fleet.py [--units 1000] [--samples 3000] [--loop-files 100] [--methods auto paper]

A simulated production fleet (``ironcal simulate --fleet``) of --units recordings of --samples samples is
calibrated by ``ironcal.fleet.run_batch`` on a local cluster of 1 and then 2 single-threaded workers, and by
a shell loop of ``ironcal fit FILE -o FILE.json`` over the first --loop-files files (one process per file,
as a script would do it; its rate is per file, so a subset measures it), and by reading and calibrating those
files one after the other in this process (what no batch can avoid: the loop's time per file over this one
is the most a batch could gain per core). Rates are recordings per second
of wall clock from the cluster being up to the last row (cluster start-up, a few seconds, is given
apart); memory is each worker's peak resident set after the batch. Then the CPU cost of one recording against
its length (read + fit, this process, one BLAS thread, best of 2 below 300 000 samples) gives the cost per sample, and with it the
estimate for 10^5 flight logs of 10^6 samples on 64 workers. Prints the markdown of docs/benchmarks.md.
"""

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")  # one core per process, before numpy loads BLAS

import argparse
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ironcal import FitOptions, calibrate, read_recording
from ironcal.errors import IroncalError
from ironcal.fleet import plan, prepare_output, run_batch, write_fleet
from ironcal.fleet.engine import connect
from ironcal.fleet.simulate import Production
from ironcal.recording import write_recording
from ironcal.sim import simulate


def peak_rss_mb() -> float:
    """This process's peak resident set, MB (Linux: ru_maxrss in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def batch(folder: Path, work: Path, workers: int, method: str) -> dict:
    """One batch on a fresh local cluster; its start-up, processing time and the workers' peak memory."""
    jobs = plan([str(folder)], options=FitOptions(method=method))
    out = prepare_output(work / f"batch-{method}-{workers}", force=True, resume=False)
    marks = {}
    t0 = time.perf_counter()
    with connect(workers=workers) as client:
        marks["up"] = time.perf_counter()
        result = run_batch(jobs, out, client=client, page=False)
        marks["done"] = time.perf_counter()
        memory = sorted(client.run(peak_rss_mb).values())
    ok = result.count("ok")
    seconds = marks["done"] - marks["up"]
    return {
        "workers": workers,
        "method": method,
        "n": len(jobs),
        "ok": ok,
        "startup_s": marks["up"] - t0,
        "seconds": seconds,
        "rate": len(jobs) / seconds,
        "fit_s": float(np.median([r["duration_s"] for r in result.rows if r["duration_s"]])),
        "memory_mb": memory,
    }


def shell_loop(folder: Path, work: Path, n_files: int, method: str) -> dict:
    """``for f in ...; do ironcal fit "$f" -o ...; done`` over the first n_files recordings."""
    ironcal = Path(sys.executable).parent / "ironcal"
    files = sorted(folder.glob("unit*.csv"))[:n_files]
    out = work / f"loop-{method}"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    (out / "files.txt").write_text("".join(f"{f}\n" for f in files))
    script = f'while read -r f; do "{ironcal}" fit "$f" --method {method} -o "{out}/$(basename "$f" .csv).json" >/dev/null 2>&1; done < "{out}/files.txt"'
    start = time.perf_counter()
    subprocess.run(["bash", "-c", script], check=False)
    seconds = time.perf_counter() - start
    return {"method": method, "n": len(files), "seconds": seconds, "rate": len(files) / seconds}


def in_process(folder: Path, n_files: int, method: str) -> dict:
    """Reading and calibrating the shell loop's files in this process, one after the other: the work a
    batch cannot avoid, so the loop's time per file over this one is the most any batch could gain per core."""
    files = sorted(folder.glob("unit*.csv"))[:n_files]
    options = FitOptions(method=method)
    start = time.perf_counter()
    for f in files:
        try:
            calibrate(read_recording(f), options=options)
        except IroncalError:
            pass  # the planted defects are refused, as in the loop and the batch
    seconds = time.perf_counter() - start
    return {"method": method, "n": len(files), "seconds": seconds, "per_file_s": seconds / len(files)}


def per_sample_cost(sizes: list[int], work: Path) -> list[dict]:
    """Read and fit time of one production unit's recording of each size, this process (best of 2)."""
    rows = []
    sensor = Production().sensor(np.random.default_rng(7), noise_uT=0.4, bits=16)
    for n in sizes:
        rec, _ = simulate(sensor, "sphere", n, seed=7)
        path = work / f"len-{n}.csv"
        write_recording(path, rec, force=True)
        reads, fits, cpu = [], [], []
        for _ in range(2 if n < 300_000 else 1):
            t, c = time.perf_counter(), time.process_time()
            loaded = read_recording(path)
            reads.append(time.perf_counter() - t)
            t = time.perf_counter()
            calibrate(loaded)
            fits.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        rows.append(
            {
                "n": n,
                "read_s": min(reads),
                "fit_s": min(fits),
                "cpu_s": min(cpu),
                "mb": path.stat().st_size / 1e6,
                "rss_mb": peak_rss_mb(),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--units", type=int, default=1000)
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--loop-files", type=int, default=100)
    parser.add_argument("--methods", nargs="+", default=["auto", "paper"])
    parser.add_argument("--sizes", type=int, nargs="+", default=[3000, 30_000, 300_000, 1_000_000])
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="ironcal-bench-fleet-"))
    try:
        folder = work / "fleet"
        t = time.perf_counter()
        write_fleet(folder, args.units, seed=1, n_samples=args.samples, n_defects=4)
        print(f"simulated {args.units} units of {args.samples} samples in {time.perf_counter() - t:.1f} s", flush=True)
        batches, loops, alone = [], [], []
        for method in args.methods:
            for workers in (1, 2):
                batches.append(batch(folder, work, workers, method))
                print(batches[-1], flush=True)
            loops.append(shell_loop(folder, work, args.loop_files, method))
            print(loops[-1], flush=True)
            alone.append(in_process(folder, args.loop_files, method))
            print(alone[-1], flush=True)
        costs = per_sample_cost(args.sizes, work)
        print(costs, flush=True)
        report(args, batches, loops, alone, costs)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def report(args, batches: list[dict], loops: list[dict], alone: list[dict], costs: list[dict]) -> None:
    date = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()[0]
    print(f"\nRun on {date} (load average {load:.1f} on {os.cpu_count()} cores when it ended).\n")
    print(
        "| method | runner | recordings | time (s) | recordings/s | per core vs the shell loop | scaling 1 → 2 | worker peak memory (MB) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for method in args.methods:
        loop = next(x for x in loops if x["method"] == method)
        one = next(b for b in batches if b["method"] == method and b["workers"] == 1)
        for b in (x for x in batches if x["method"] == method):
            per_core = b["rate"] / b["workers"] / loop["rate"]
            scaling = f"{b['rate'] / one['rate']:.2f}×" if b["workers"] == 2 else ""
            memory = ", ".join(f"{m:.0f}" for m in b["memory_mb"])
            print(
                f"| {method} | batch, {b['workers']} worker{'s' if b['workers'] > 1 else ''} "
                f"(start-up {b['startup_s']:.1f} s) | {b['n']} | {b['seconds']:.1f} | {b['rate']:.2f} | "
                f"{per_core:.1f}× | {scaling} | {memory} |"
            )
        print(
            f"| {method} | shell loop of `ironcal fit` | {loop['n']} | {loop['seconds']:.1f} | {loop['rate']:.2f} | 1× | | |"
        )
    print(
        "\nThe most a batch could gain per core: the shell loop's time per file over the same files read and "
        "calibrated one after the other in one process (no start-up, no Dask, no output):\n"
    )
    print("| method | shell loop, s per file | in one process, s per file | bound per core | batch, 1 worker |")
    print("|---|---:|---:|---:|---:|")
    for method in args.methods:
        loop = next(x for x in loops if x["method"] == method)
        inner = next(x for x in alone if x["method"] == method)
        one = next(b for b in batches if b["method"] == method and b["workers"] == 1)
        bound = (1 / loop["rate"]) / inner["per_file_s"]
        per_core = one["rate"] / loop["rate"]
        print(
            f"| {method} | {1 / loop['rate']:.3f} | {inner['per_file_s']:.4f} | {bound:.1f}× | "
            f"{per_core:.1f}× ({100 * per_core / bound:.0f} % of the bound) |"
        )
    print("\nCost of one recording against its length (this process, one BLAS thread, `--method auto`):\n")
    print("| samples | CSV (MB) | read (s) | fit (s) | read + fit, CPU (s) | process peak memory so far (MB) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for c in costs:
        print(
            f"| {c['n']:,} | {c['mb']:.1f} | {c['read_s']:.3f} | {c['fit_s']:.3f} | {c['cpu_s']:.3f} | "
            f"{c['rss_mb']:.0f} |"
        )
    big = costs[-2:]  # the two longest recordings: the cost per sample is the slope between them
    n = np.array([c["n"] for c in big], dtype=float)
    cpu = np.array([c["cpu_s"] for c in big])
    slope, fixed = np.polyfit(n, cpu, 1) if len(big) > 1 else (cpu[0] / n[0], 0.0)
    memory = (big[-1]["rss_mb"] - big[0]["rss_mb"]) / (n[-1] - n[0]) if len(big) > 1 else 0.0
    per_log = fixed + slope * 1e6
    hours = 1e5 * per_log / 64 / 3600
    print(
        f"\nPer sample: {slope * 1e6:.1f} µs of CPU (read and fit; the slope between the "
        f"{' and '.join(f'{int(x):,}' for x in n)}-sample recordings, {fixed:+.2f} s at zero length), and "
        f"{memory * 1e3:.2f} kB of peak memory. A flight log of 10⁶ samples: {per_log:.0f} s of CPU and about "
        f"{memory * 1e6 / 1e3:.1f} GB; 10⁵ such logs on 64 workers: 10⁵ × {per_log:.0f} s / 64 = {hours:.0f} h "
        f"({1e5 * per_log / 3600:,.0f} core-hours), if the file system feeds 64 workers and each has that memory."
    )


if __name__ == "__main__":
    main()
