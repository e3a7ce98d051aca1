"""Campaigns: an experiment's independent tasks run on Ray or a process pool, each row saved as it finishes.

`run_campaign(function, tasks, key=..., csv_path=...)` calls ``function(task)``
(a module-level function returning one dict row) for every task and keeps the
CSV on disk up to date:

* every finished row is appended at once (flushed and fsynced), so an
  interrupted campaign (Ctrl-C, a killed job, a lost node) loses only the
  tasks that were running; a row with a column the file has not seen yet
  rewrites the file atomically (temp file + os.replace), so it stays rectangular;
* the first column, ``task``, is ``key(task)``: a stable id that
  ``resume=True`` uses to skip the tasks that already have a row;
* a task that raises is recorded with its one-line message in an ``error``
  column and counted as a failure; it does not stop the campaign, and a
  resumed campaign runs it again;
* at the end the file is rewritten in task order (one row per task), so the
  table does not depend on the backend, the number of workers or how often the
  campaign was interrupted.

Backends: "ray" (a local Ray runtime with `workers` CPUs, or the cluster at
`address`; needs the extra ``pip install '.[cluster]'``), "process" (spawned
worker processes: a fresh interpreter each, so no Drake or solver state is
shared through fork), "serial" (this process; tests and debugging) and "auto"
(Ray when it is installed, else the process pool).
"""

from __future__ import annotations

import csv
import importlib
import numbers
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Callable, Iterator, Sequence

from drake_prepush.errors import InputError, PrepushError
from drake_prepush.experiments.common import _cell

BACKENDS = ("auto", "ray", "process", "serial")
TASK, ERROR = "task", "error"


class ClusterUnavailable(PrepushError):
    """The Ray backend was asked for and Ray is not installed, or no cluster answers at --address."""


def run_campaign(function: Callable[[object], dict], tasks: Sequence, *, key: Callable[[object], str],
                 csv_path, columns: Sequence[str] | None = None, backend: str = "auto", workers: int = 2,
                 address: str | None = None, resume: bool = False, label: str = "campaign",
                 preload: Sequence[str] = ()) -> list[dict]:
    """Runs function(task) for every task not yet done and returns the final CSV's rows in task order.

    The rows returned are read back from `csv_path` (dicts of strings, as
    `common.read_csv` gives), so they include the rows a resumed campaign
    found on disk and agree with the file. `columns` fixes the order of the
    first columns after ``task`` (columns a row adds come after them). `preload`
    names modules every worker imports before its first task (the package is
    edited while long runs go on, and a module first imported mid-run could come
    from a newer checkout than the ones imported before it). backend="auto" runs in this process when
    workers == 1 and no address is given (starting Ray takes seconds). With an
    address, the cluster's CPUs, not `workers`, decide how many tasks run at
    once, and every node needs this package installed. Raises InputError for bad
    arguments and ClusterUnavailable when backend="ray" and Ray is not
    installed or no cluster answers at `address`.
    """
    tasks = list(tasks)
    backend = _choose_backend(backend, workers, address)
    keys = [str(key(task)) for task in tasks]
    _check_unique(keys)
    sink = CsvSink(Path(csv_path), columns or (), resume=resume)
    todo = [index for index, task_key in enumerate(keys) if task_key not in sink.finished]
    runner = {"ray": _run_ray, "process": _run_process, "serial": _run_serial}[backend]
    failures = 0
    with _progress(label, total=len(tasks), done=len(tasks) - len(todo)) as progress:
        outcomes = runner(function, [tasks[i] for i in todo], workers=workers, address=address,
                          preload=tuple(preload))
        try:
            for position, ok, value in outcomes:
                sink.add({TASK: keys[todo[position]], **(value if ok else {ERROR: value})})
                failures += not ok
                progress.set_postfix(failed=failures, refresh=False)
                progress.update(1)
        finally:
            outcomes.close()        # stops the workers on Ctrl-C before the KeyboardInterrupt goes on
    sink.finish(keys)
    if failures:
        print(f"[{label}] {failures} of {len(todo)} tasks failed: see the '{ERROR}' column of "
              f"{csv_path}; run again with resume to retry them", file=sys.stderr)
    with open(csv_path, newline="") as stream:
        return list(csv.DictReader(stream))


# ----------------------------------------------------------------------------- arguments

def ray_available() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def _choose_backend(backend: str, workers, address: str | None = None) -> str:
    if backend not in BACKENDS:
        raise InputError(f"--backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise InputError(f"--workers {workers!r}: expected a positive integer")
    if backend == "auto":
        if workers == 1 and not address:
            return "serial"
        return "ray" if ray_available() else "process"
    if backend == "ray" and not ray_available():
        raise ClusterUnavailable("--backend ray: Ray is not installed; install it with pip install '.[cluster]'")
    return backend


def _check_unique(keys: list[str]) -> None:
    seen: set = set()
    for task_key in keys:
        if task_key in seen:
            raise InputError(f"task key {task_key!r}: used by two tasks; expected a unique id per task")
        seen.add(task_key)


# ----------------------------------------------------------------------------- the CSV

class CsvSink:
    """The campaign's CSV: rows appended as they finish, the header grown atomically, sorted at the end."""

    def __init__(self, path: Path, columns: Sequence[str], resume: bool):
        self.path = path
        self.columns = [c for c in columns if c not in (TASK, ERROR)]
        self.rows: list[dict] = []              # every row in the file, as text cells, in file order
        self.fields: list[str] = [TASK, *self.columns]
        if resume and path.exists():
            with open(path, newline="") as stream:
                reader = csv.DictReader(stream)
                self.rows = [dict(row) for row in reader]
            if reader.fieldnames and TASK not in reader.fieldnames:
                raise InputError(f"--resume: {path} has no '{TASK}' column; expected a campaign's CSV")
            self._extend(reader.fieldnames or ())
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
        self._rewrite(self.rows)

    @property
    def finished(self) -> set:
        """Keys of the tasks with a row and no error."""
        return {row[TASK] for row in self.rows if not row.get(ERROR)}

    def add(self, row: dict) -> None:
        text = {name: str(_cell(value)) for name, value in row.items()}
        self.rows.append(text)
        if self._extend(text):
            self._rewrite(self.rows)
            return
        with open(self.path, "a", newline="") as stream:
            csv.DictWriter(stream, fieldnames=self.fields).writerow(text)
            stream.flush()
            os.fsync(stream.fileno())

    def finish(self, keys: list[str]) -> None:
        """Rewrites the file with one row per task in task order: its last row without error, else its
        last row. Rows of tasks not in `keys` (a resumed file of other settings) are dropped."""
        latest: dict = {}
        for row in self.rows:
            if not row.get(ERROR) or latest.get(row[TASK], {}).get(ERROR, "x"):
                latest[row[TASK]] = row
        rows = [latest[k] for k in keys if k in latest]
        # Columns in task order (not completion order), so every backend writes the same header.
        self.fields = [TASK, *self.columns]
        self._extend(name for row in rows for name in row)
        if ERROR in self.fields and not any(row.get(ERROR) for row in rows):
            self.fields.remove(ERROR)           # every failed task succeeded on resume
            rows = [{name: text for name, text in row.items() if name != ERROR} for row in rows]
        self.rows = rows
        self._rewrite(rows)

    def _extend(self, names) -> bool:
        """Adds new column names (``error`` kept last); True if there were any."""
        new = [name for name in dict.fromkeys(names) if name not in self.fields]
        if not new:
            return False
        has_error = ERROR in self.fields or ERROR in new
        self.fields = [f for f in self.fields if f != ERROR] + [n for n in new if n != ERROR]
        self.fields += [ERROR] if has_error else []
        return True

    def _rewrite(self, rows: list[dict]) -> None:
        handle, temp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
        try:
            with os.fdopen(handle, "w", newline="") as stream:
                writer = csv.DictWriter(stream, fieldnames=self.fields, restval="")
                writer.writeheader()
                writer.writerows(rows)
                stream.flush()
                os.fsync(stream.fileno())
            os.replace(temp, self.path)
        except BaseException:
            Path(temp).unlink(missing_ok=True)
            raise


# ----------------------------------------------------------------------------- running one task

def _preload(modules: Sequence[str]) -> None:
    for name in modules:
        importlib.import_module(name)


def _attempt(function: Callable, task, preload: Sequence[str] = ()) -> tuple[bool, object]:
    """(True, row) or (False, one-line error): a task's exception travels as text, since not every
    exception pickles. KeyboardInterrupt and SystemExit are not caught: they stop the campaign."""
    try:
        _preload(preload)
        row = function(task)
    except Exception as error:      # noqa: BLE001 - a failed task is recorded, not fatal
        return False, one_line(error)
    if not isinstance(row, dict):
        return False, f"the task returned {type(row).__name__}; expected a dict (one CSV row)"
    clash = {TASK, ERROR} & set(row)
    if clash:
        return False, f"the task's row has the column {sorted(clash)[0]!r}, which the campaign reserves"
    return True, row


def one_line(error: BaseException, limit: int = 300) -> str:
    # Ray colours its messages: drop the terminal escapes, keep the text.
    text = " ".join(re.sub(r"\x1b\[[0-9;]*m", "", f"{type(error).__name__}: {error}").split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


# ----------------------------------------------------------------------------- backends
# Each yields (position in `tasks`, ok, row or error text) as tasks finish; closing the generator early
# (Ctrl-C, an exception in the caller) stops the workers.

def _run_serial(function, tasks, *, preload, **_) -> Iterator:
    for position, task in enumerate(tasks):
        yield (position, *_attempt(function, task, preload))


def _run_process(function, tasks, *, workers, preload, **_) -> Iterator:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if not tasks:
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=multiprocessing.get_context("spawn"),
                               initializer=_preload, initargs=(preload,))
    finished = False
    try:
        futures = {pool.submit(_attempt, function, task): position for position, task in enumerate(tasks)}
        for future in as_completed(futures):
            try:
                ok, value = future.result()
            except Exception as error:      # noqa: BLE001 - a crashed worker (BrokenProcessPool), unpicklable task
                ok, value = False, one_line(error)
            yield futures[future], ok, value
        finished = True
    finally:
        if not finished:
            # Stop the workers now instead of waiting for their running tasks (no orphaned solver).
            for process in list((getattr(pool, "_processes", None) or {}).values()):
                process.terminate()
        pool.shutdown(wait=finished, cancel_futures=True)


def _run_ray(function, tasks, *, workers, address, preload) -> Iterator:
    import ray

    if not tasks:
        return
    started = not ray.is_initialized()
    if started:
        _start_ray(ray, workers, address)
    finished, pending = False, {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_attempt)
        function_ref = ray.put(function)
        pending = {remote.remote(function_ref, task, preload): position for position, task in enumerate(tasks)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                position = pending.pop(ref)
                try:
                    ok, value = ray.get(ref)
                except Exception as error:  # noqa: BLE001 - a lost worker or node, a task that cannot unpickle
                    ok, value = False, one_line(error)
                yield position, ok, value
        finished = True
    finally:
        # Interrupted: a runtime this call started goes down with its workers (ray.shutdown); on a cluster
        # it joined, the pending tasks are cancelled. Not force-cancelled: Ray 2.x can abort the driver
        # when a task finishes while it is force-cancelled ("Tried to complete task that was not pending").
        if not finished and not started:
            for ref in pending:
                try:
                    ray.cancel(ref)
                except Exception:  # noqa: BLE001 - a task that finished meanwhile
                    pass
        if started:
            ray.shutdown()


def _start_ray(ray, workers: int, address: str | None) -> None:
    """A local runtime with `workers` CPUs, or a connection to the cluster at `address` (whose CPUs
    then decide how many tasks run at once)."""
    if not address:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
        return
    _check_reachable(address)
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    except (ConnectionError, ValueError, RuntimeError) as error:
        raise ClusterUnavailable(f"--address {address!r}: cannot join a Ray cluster there ({one_line(error)}); "
                                 "expected the address `ray start --head` printed, or 'auto'") from None


def _check_reachable(address: str) -> None:
    """Fails at once for a HOST:PORT nobody listens on (Ray itself retries a missing cluster for a minute)."""
    import socket

    host, _, port = address.rpartition(":")
    if "://" in address or not host or not port.isdigit():
        return                      # "auto", "ray://HOST:PORT" (Ray client): left to Ray
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as error:
        raise ClusterUnavailable(f"--address {address!r}: no Ray cluster answers there ({error.strerror or error}); "
                                 "expected the address `ray start --head` printed") from None


# ----------------------------------------------------------------------------- progress

def _progress(label: str, total: int, done: int):
    """A tqdm bar on stderr (done/total, failures, ETA); in a log file a line at most every 30 s."""
    from tqdm import tqdm

    tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
    bar = tqdm(total=total, initial=done, desc=label, unit="task", file=sys.stderr, dynamic_ncols=True,
               mininterval=0.2 if tty else 30.0, smoothing=0.1)
    bar.set_postfix(failed=0, refresh=False)
    return bar
