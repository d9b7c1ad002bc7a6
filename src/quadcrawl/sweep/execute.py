"""Running a sweep's runs: one function per run (:func:`run_one`), on a local process pool or on Ray.

Both executors take the same tasks and give the same rows: only where :func:`run_one` runs differs. At most
``slots`` runs are in flight at a time (the pool's workers, the Ray cluster's CPUs). A run that raises is a row
with ``status = "crashed"`` and its error; a worker process that dies (a segfault, the OOM killer) breaks a
process pool, and the runs then in flight are each run again alone in a fresh process, so the one that
killed its worker is recorded as crashed and the others run normally.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from quadcrawl.sweep.expand import Run
from quadcrawl.sweep.spec import SweepError

__all__ = ["ProcessExecutor", "RayExecutor", "crashed_row", "flatten", "run_one"]

RunFn = Callable[[Run], dict[str, Any]]


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables flattened to dotted keys (``reflexes.step``); lists of plain values stay lists, lists
    holding tables become their JSON text (one type per column)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, list | tuple) and any(isinstance(v, Mapping | list | tuple) for v in value):
            out[name] = json.dumps(value)
        elif isinstance(value, tuple):
            out[name] = list(value)
        else:
            out[name] = value
    return out


def _row(run: Run, status: str, error: str | None, wall_s: float, metrics: Mapping[str, Any] | None) -> dict:
    row: dict[str, Any] = {
        "run": run.index,
        "key": run.key,
        "seed": run.seed,
        "cell": run.cell,
        **{f"vary.{k}": v for k, v in run.values.items()},
        "status": status,
        "error": error,
        "run_wall_s": round(wall_s, 3),
        "scenario_json": json.dumps(run.scenario),  # the run's whole scenario (a generator's draws included)
    }
    if metrics is None:
        row["success"] = False  # a crashed run is a failure; status says it crashed
    else:
        row.update({k: v for k, v in flatten(metrics).items() if k != "seed"})
    return row


def crashed_row(run: Run, error: str, wall_s: float = 0.0) -> dict[str, Any]:
    """The row of a run that did not finish: ``status = "crashed"``, ``success = False``, its error."""
    return _row(run, "crashed", error, wall_s, None)


def run_one(run: Run) -> dict[str, Any]:
    """Run one sweep run headless and return its flat row: every metric (dotted keys) with the run's seed,
    grid cell, varied values (``vary.KEY``), ``status`` ("ok" or "crashed"), ``error``, ``run_wall_s`` and
    ``scenario_json`` (the run's whole scenario table)."""
    t0 = time.perf_counter()
    try:
        from quadcrawl.sim.runner import RunOptions, run_scenario
        from quadcrawl.sim.scenario import parse_scenario

        scenario = parse_scenario(run.scenario, run.source)
        metrics = run_scenario(scenario, RunOptions(write_log=False)).metrics
    except Exception as exc:  # any failure of this run is recorded; the sweep goes on
        message = " ".join(str(exc).split()) or repr(exc)
        return crashed_row(run, f"{type(exc).__name__}: {message}", time.perf_counter() - t0)
    return _row(run, "ok", None, time.perf_counter() - t0, metrics)


class ProcessExecutor:
    """A local pool of ``workers`` processes (spawned: a fresh interpreter each, no state shared with the
    parent), each taking one run at a time."""

    def __init__(self, workers: int, fn: RunFn = run_one) -> None:
        if workers < 1:
            raise SweepError(f"--workers: {workers} must be >= 1")
        self.slots = workers
        self.fn = fn
        self.label = f"{workers} local process{'es' if workers > 1 else ''}"

    def _pass(
        self, runs: Iterable[Run], workers: int, suspects: list[Run], rest: list[Run]
    ) -> Iterator[dict[str, Any]]:
        """Rows of ``runs`` on a fresh pool; when the pool breaks, the runs in flight go to ``suspects`` and
        those not started to ``rest``."""
        queue = deque(runs)
        if not queue:
            return
        workers = min(workers, len(queue))
        pending: dict[Any, Run] = {}
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
        try:
            while queue or pending:
                while queue and len(pending) < workers:
                    run = queue.popleft()
                    pending[pool.submit(self.fn, run)] = run
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                broken = False
                for future in done:
                    run = pending.pop(future)
                    try:
                        row = future.result()
                    except BrokenProcessPool:
                        suspects.append(run)
                        broken = True
                        continue
                    except Exception as exc:  # fn raised outside its own guard (a pickling problem)
                        row = crashed_row(run, f"{type(exc).__name__}: {exc}")
                    yield row
                if broken:
                    suspects.extend(pending.values())
                    pending.clear()
                    rest.extend(queue)
                    queue.clear()
        finally:
            pool.shutdown(wait=not pending, cancel_futures=True)

    def rows(self, runs: Iterable[Run]) -> Iterator[dict[str, Any]]:
        todo = list(runs)
        while todo:
            suspects: list[Run] = []
            rest: list[Run] = []
            yield from self._pass(todo, self.slots, suspects, rest)
            # a worker died running one of the runs in flight: run each of them alone to find which
            for run in suspects:
                alone: list[Run] = []
                yield from self._pass([run], 1, alone, [])
                if alone:
                    yield crashed_row(run, "the worker process died (a crash outside Python: segfault, out of memory)")
            todo = rest

    def close(self) -> None:
        pass


class RayExecutor:
    """Ray tasks, one per run (1 CPU each), on the cluster at ``address``, or on one started on this machine
    with ``address = "local"`` (``num_cpus = workers``)."""

    def __init__(self, address: str, workers: int | None = None, fn: RunFn = run_one) -> None:
        try:
            import ray
        except ImportError:
            raise SweepError(f"--ray {address}: Ray is not installed (pip install 'quadcrawl[ray]')") from None
        if workers is not None and workers < 1:
            raise SweepError(f"--workers: {workers} must be >= 1")
        self.ray = ray
        local = address == "local"
        if not local:
            _check_reachable(address)
        try:
            if local:
                cpus = workers or os.cpu_count() or 1
                ray.init(  # a new instance even where one runs; its workers inherit this environment
                    address="local",
                    num_cpus=cpus,
                    include_dashboard=False,
                    log_to_driver=False,
                    object_store_memory=100 * 1024 * 1024,
                    logging_level=logging.WARNING,
                )
            else:
                ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
        except Exception as exc:  # a wrong address, a cluster that does not answer
            raise SweepError(f"--ray {address}: cannot start or reach Ray: {type(exc).__name__}: {exc}") from None
        cluster_cpus = int(ray.cluster_resources().get("CPU", 1))
        self.slots = workers if (workers and not local) else cluster_cpus
        self.label = f"Ray ({'local, ' if local else address + ', '}{cluster_cpus} CPUs)"
        self.task = ray.remote(num_cpus=1, max_retries=0)(fn)

    def rows(self, runs: Iterable[Run]) -> Iterator[dict[str, Any]]:
        ray = self.ray
        queue = deque(runs)
        pending: dict[Any, Run] = {}
        try:
            while queue or pending:
                while queue and len(pending) < self.slots:
                    run = queue.popleft()
                    pending[self.task.remote(run)] = run
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    run = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except Exception as exc:  # the worker died, or the task could not run
                        first = " ".join(str(exc).split())[:300]
                        row = crashed_row(run, f"{type(exc).__name__}: {first}")
                    yield row
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        self.ray.shutdown()


def _check_reachable(address: str) -> None:
    """Fail at once, naming the address, where nothing listens at a ``[ray://]host:port`` address (Ray itself
    waits minutes for a cluster that is not there)."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not host:
        return  # "auto" and other forms Ray resolves itself
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=5.0).close()
    except OSError as exc:
        raise SweepError(f"--ray {address}: nothing answers at {host}:{port} ({exc.strerror or exc})") from None
