"""Fleets and production lines: calibrate many recordings on a Dask cluster and see which devices stand out.

The parts, one module each::

    inputs   globs, folders, manifests -> Job (device id, path, FitOptions)
    task     run_job: one recording -> ironcal.calibrate -> cal/<device_id>.json and its row
    engine   run_batch: the jobs on Dask (a LocalCluster or a scheduler's address), results and page
    results  the table's columns, results.parquet and results.csv
    family   the out-of-family rule (robust distance from the fleet median, in MAD units)
    page     fleet.html (figures in figures.py)
    compare  two batches: change of offset and matrix, heading difference, drift
    simulate a production fleet with planted defects, and its truth

In a few lines::

    from ironcal.fleet import plan, prepare_output, run_batch
    from ironcal import FitOptions
    jobs = plan(["line7/*.csv"], options=FitOptions(field_ut=48.2))
    result = run_batch(jobs, prepare_output("out", force=False, resume=False), workers=4)

Dask and pyarrow (``pip install 'ironcal[fleet]'``) are imported only by the engine, the results files
and compare; the rest needs only ironcal's own dependencies. Names are imported when first used.
"""

from importlib import import_module
from typing import TYPE_CHECKING

_EXPORTS = {
    "Job": "ironcal.fleet.inputs",
    "ReadOptions": "ironcal.fleet.inputs",
    "plan": "ironcal.fleet.inputs",
    "read_manifest": "ironcal.fleet.inputs",
    "run_job": "ironcal.fleet.task",
    "run_batch": "ironcal.fleet.engine",
    "prepare_output": "ironcal.fleet.engine",
    "remove_unused_output": "ironcal.fleet.engine",
    "connect": "ironcal.fleet.engine",
    "require": "ironcal.fleet.engine",
    "BatchResult": "ironcal.fleet.engine",
    "read_results": "ironcal.fleet.results",
    "write_results": "ironcal.fleet.results",
    "COLUMNS": "ironcal.fleet.results",
    "flag": "ironcal.fleet.family",
    "compare_batches": "ironcal.fleet.compare",
    "write_comparison": "ironcal.fleet.compare",
    "simulate_fleet": "ironcal.fleet.simulate",
    "write_fleet": "ironcal.fleet.simulate",
    "Production": "ironcal.fleet.simulate",
}

__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:
    from ironcal.fleet.compare import compare_batches, write_comparison
    from ironcal.fleet.engine import BatchResult, connect, prepare_output, remove_unused_output, require, run_batch
    from ironcal.fleet.family import flag
    from ironcal.fleet.inputs import Job, ReadOptions, plan, read_manifest
    from ironcal.fleet.results import COLUMNS, read_results, write_results
    from ironcal.fleet.simulate import Production, simulate_fleet, write_fleet
    from ironcal.fleet.task import run_job


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ironcal.fleet' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
