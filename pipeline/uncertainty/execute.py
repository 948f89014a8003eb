"""Execution on Dask: a local cluster (one single-threaded worker process per core) or any
running cluster by address; batches of evaluations per task; checkpoints; progress.

- :func:`dask_client` opens a :class:`distributed.Client` on ``scheduler`` (e.g.
  ``tcp://host:8786``) or on a new :class:`distributed.LocalCluster` of ``workers`` processes
  (default: the machine's cores), one thread each (the nanny's default environment pins BLAS
  and OpenMP to one thread, so a worker's arithmetic does not depend on the machine's load).
- :func:`run_batches` submits one task per batch (a batch is many evaluations, never one),
  shows progress on stderr, writes each finished batch to the checkpoint directory (JSON,
  floats round-trip exactly) and on a re-run loads what is there instead of recomputing: an
  interrupted run resumes. A checkpoint's name is the hash of the batch's whole input (and of
  the code it runs), so a changed seed, distribution, parameter or code never reuses
  a stale one.
- A batch whose task fails (a worker lost, an exception outside the per-draw guard) is
  returned as :class:`BatchFailure`, not raised, and is not checkpointed (a resume retries
  it). Failures inside a draw are the evaluator's business (:func:`evaluate_safe` records
  them per draw).
- Results never depend on the number of workers: every batch is a pure function of its
  payload, and the caller assembles the batches in its own order.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, is_dataclass
from pathlib import Path

from pipeline.uncertainty.inputs import UncertaintyError

__all__ = ["BatchFailure", "dask_client", "run_batches", "code_fingerprint", "batch_key",
           "analysis_batch", "Progress"]

PIPELINE_DIR = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class BatchFailure:
    error: str


def code_fingerprint() -> str:
    """Hash of the code a batch runs (the checkpoints' code key): the source of every loaded
    ``pipeline`` module and the packaged data files those modules declare they read
    (``DATA_FILES``, the convention of stages/deps.py). Called once the evaluator is
    imported; files of the package the run cannot reach are neither read nor hashed."""
    paths = set()
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] != "pipeline" or not getattr(module, "__file__", None):
            continue
        paths.add(Path(module.__file__).resolve())
        for entry in getattr(module, "DATA_FILES", ()):
            paths.add((PIPELINE_DIR / "data" / entry).resolve())
    h = hashlib.sha1()
    for path in sorted(paths):
        h.update(str(path.relative_to(PIPELINE_DIR)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _jsonable(obj):
    if is_dataclass(obj):
        return _jsonable(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return obj


def batch_key(fn: Callable, payload, code: str) -> str:
    text = json.dumps([fn.__module__, fn.__qualname__, code, _jsonable(payload)],
                      sort_keys=True, allow_nan=True)
    return hashlib.sha1(text.encode()).hexdigest()


@contextmanager
def dask_client(*, scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """A ``distributed.Client``: on ``scheduler`` if given, else on a local cluster."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise UncertaintyError(f"scheduler: cannot connect to {scheduler} ({exc})") \
                from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


class Progress:
    """Progress on stderr: done / total batches and evaluations, failures, elapsed, left."""

    def __init__(self, label: str, total: int, *, evaluations: int, every_s: float = 5.0,
                 stream=None, enabled: bool = True):
        self.label, self.total, self.evaluations = label, total, evaluations
        self.every_s, self.enabled = every_s, enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.last = -math.inf
        self.done = self.failed = self.loaded = 0

    def update(self, *, failed: bool = False, loaded: bool = False, force: bool = False):
        self.done += 1
        self.failed += failed
        self.loaded += loaded
        if loaded and not force and self.done < self.total:
            return  # loading is quick: one line after it (resumed), then as computed
        now = time.perf_counter()
        if not self.enabled or not (force or self.done == self.total
                                    or now - self.last >= self.every_s):
            return
        self.last = now
        elapsed = now - self.start
        computed = self.done - self.loaded
        rate = computed / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.nan
        extra = f", {self.loaded} from checkpoints" if self.loaded else ""
        fails = f", {self.failed} failed" if self.failed else ""
        eta = f", about {left:.0f} s left" if math.isfinite(left) and self.done < self.total \
            else ""
        print(f"{self.label}: {self.done}/{self.total} batches "
              f"({100.0 * self.done / self.total:.0f} %, {self.evaluations} evaluations in all)"
              f"{extra}{fails}, {elapsed:.0f} s{eta}", file=self.stream, flush=True)


def _write_atomic(path: Path, obj) -> None:
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(obj, allow_nan=True), encoding="utf-8")
    os.replace(tmp, path)


def run_batches(client, fn: Callable, payloads: list, *, checkpoint_dir: str | Path | None =
                None, label: str = "uncertainty", evaluations: int | None = None,
                progress: bool = True) -> list:
    """``fn(payload)`` for every payload, on ``client`` (None: here, in order), resuming from
    and writing to ``checkpoint_dir``. Returns the results in the payloads' order (a failed
    batch: :class:`BatchFailure`). ``fn`` must be importable by the workers and return
    JSON-serialisable data."""
    code = code_fingerprint() if checkpoint_dir is not None else ""
    keys = [batch_key(fn, p, code) for p in payloads]
    results: list = [None] * len(payloads)
    ckpt = Path(checkpoint_dir) if checkpoint_dir is not None else None
    if ckpt is not None:
        ckpt.mkdir(parents=True, exist_ok=True)
    bar = Progress(label, len(payloads), evaluations=evaluations or len(payloads),
                   enabled=progress)
    todo = []
    for i, key in enumerate(keys):
        path = ckpt / f"{key}.json" if ckpt is not None else None
        if path is not None and path.exists():
            try:
                results[i] = json.loads(path.read_text(encoding="utf-8"))
                bar.update(loaded=True)
                continue
            except (OSError, json.JSONDecodeError):
                path.unlink(missing_ok=True)  # a torn file: recompute
        todo.append(i)
    if bar.loaded and progress and bar.done < bar.total:
        print(f"{label}: resumed, {bar.loaded} of {bar.total} batches from {ckpt}",
              file=sys.stderr, flush=True)

    def finish(i: int, value) -> None:
        results[i] = value
        if ckpt is not None and not isinstance(value, BatchFailure):
            _write_atomic(ckpt / f"{keys[i]}.json", value)
        bar.update(failed=isinstance(value, BatchFailure))

    if client is None:
        for i in todo:
            try:
                value = fn(payloads[i])
            except Exception as exc:
                value = BatchFailure(f"{type(exc).__name__}: {exc}")
            finish(i, value)
        return results
    from distributed import as_completed

    futures = {client.submit(fn, payloads[i], key=f"{label}-{i}-{keys[i][:16]}",
                             pure=False): i
               for i in todo}
    for fut in as_completed(list(futures)):
        i = futures[fut]
        try:
            value = fut.result()
        except Exception as exc:  # a lost worker, a crash outside the per-draw guard
            value = BatchFailure(f"{type(exc).__name__}: {exc}")
        fut.release()
        finish(i, value)
    return results


def analysis_batch(payload: dict) -> list[dict]:
    """A worker's batch of analyses: one subject-task, several draws. ``payload``:
    ``{"subject_task": SubjectTask fields, "names": [...], "draws": [[index, [values]]...],
    "params": base params}``. Returns one record per draw (``draw`` and the outputs)."""
    from pipeline.uncertainty.model import SubjectTask, evaluate_safe

    st = payload["subject_task"]
    if isinstance(st, dict):
        st = SubjectTask(**{**st, "nemg": tuple(tuple(x) for x in st["nemg"])})
    names = payload["names"]
    out = []
    for index, values in payload["draws"]:
        rec = evaluate_safe(st, dict(zip(names, values, strict=True)), payload["params"])
        rec["draw"] = int(index)
        out.append(rec)
    return out
