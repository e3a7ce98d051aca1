"""What every experiment shares: seeded instances, the campaign of its tasks, and the writers.

An experiment writes into its output folder

* ``NAME.csv``: the raw results, one row per run (the table and the figure are
  computed from this file, read back from disk, so they cannot disagree with it);
* ``NAME.md``: the Markdown table, with the settings and notes under it;
* ``NAME.png``: the figure (matplotlib, Agg backend);
* ``NAME.json``: the metadata: the command, the date, the settings, the wall
  time and the notes, which `scripts/make_experiments_md.py` puts in EXPERIMENTS.md.

Parallelism: `Run.campaign` runs an experiment's independent tasks through
`experiments.campaign.run_campaign` (Ray when installed, else spawned worker
processes; every finished row is appended to the CSV at once, and --resume
skips the tasks that have one). Every task carries its own seed, so the
results do not depend on which worker ran it or in what order; wall-clock
timings do depend on the machine's load, and the metadata records the load.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from drake_prepush import files as file_io   # `files` is a local name below
from drake_prepush.errors import InputError, PrepushError

OBJECTS = ("square", "t_shape", "l_shape")          # numerical study (docs/mechanics.md)
SIM_OBJECTS = ("sim_square", "sim_t_shape", "sim_l_shape")   # simulated execution ([P] Table II)
OBJECT_LABELS = {"square": "square", "t_shape": "T", "l_shape": "L",
                 "sim_square": "square (Table II)", "sim_t_shape": "T (Table II)",
                 "sim_l_shape": "L (Table II)"}


@dataclass
class ExperimentResult:
    """What `run_NAME` returns: the files it wrote and the table it printed."""

    name: str
    out_dir: Path
    header: list
    rows: list                                   # table rows (lists of formatted cells)
    summary: list = field(default_factory=list)  # lines printed after the table
    files: dict = field(default_factory=dict)    # "csv", "md", "png", "json" -> Path

    def text(self) -> str:
        return "\n".join([markdown_table(self.header, self.rows), *self.summary])


# ----------------------------------------------------------------------------- seeds and instances

def task_seed(seed: int, *keys) -> int:
    """A 31-bit seed for one task, from the experiment seed and the task's identity.

    np.random.SeedSequence mixes the keys, so neighbouring tasks get unrelated
    streams and adding a task does not change the others' seeds.
    """
    words = [int(seed)] + [_key_word(k) for k in keys]
    return int(np.random.SeedSequence(words).generate_state(1)[0] & 0x7FFFFFFF)


def _key_word(key) -> int:
    if isinstance(key, (int, np.integer)):
        return int(key) & 0xFFFFFFFF
    # Stable across runs (unlike hash()), and of the whole text: the first bytes alone made every
    # sim_* object draw the same seeds.
    return zlib.crc32(str(key).encode())


def holding_starts(scenario, rng, count: int, *, theta_limit_rad: float | None = None,
                   batch: int | None = None) -> np.ndarray:
    """(count, 3) seeded start states, uniform in the pad region and |theta| <= theta_limit_rad (default:
    the scenario's limit), where the grasp holds the object against gravity (grasp_margin > 0).

    rng: a numpy Generator or a seed (np.random.default_rng(rng)). Candidates are drawn with
    geometry.sample_poses, `batch` at a time (default 4 * count), and those where no push is possible
    (part of the T's stem, where the pinch cannot carry the object's weight) are skipped, so every
    experiment gets `count` usable starts, in draw order, and every planner sees the same ones.
    """
    from drake_prepush import geometry, mechanics
    from drake_prepush.plan import holding_parts

    rng = np.random.default_rng(rng)
    limit = scenario.problem.theta_limit_rad if theta_limit_rad is None else theta_limit_rad
    batch = 4 * count if batch is None else batch
    nowhere = not holding_parts(scenario)   # the pad region misses the strip where the grasp holds
    chosen: list = []
    drawn = 0
    while len(chosen) < count and drawn < HOLDING_DRAWS * batch and not (nowhere and drawn):
        drawn += batch
        for pose in geometry.sample_poses(scenario.pad_region, rng, batch, limit):
            if mechanics.grasp_margin(scenario, pose[:2]) > 0:
                chosen.append(pose)
                if len(chosen) == count:
                    break
    if len(chosen) < count:
        width = mechanics.grasp_holding_half_width(scenario)
        weight = scenario.object.mass_kg * scenario.gravity_mps2
        budget = scenario.grasp.friction_budget_N
        where = (f"its friction budget of {budget:g} N is below the object's weight of {weight:.3g} N, so it holds "
                 f"it nowhere" if not width > 0 else
                 f"its friction budget of {budget:g} N carries the object's weight of {weight:.3g} N only with the "
                 f"pad within {width:.3g} m of the centre of mass across (x)")
        raise InputError(
            f"scenario {file_io.quote(scenario.name)}: the grasp holds the object against gravity at {len(chosen)} "
            f"of {drawn} pad positions drawn over its pad region, not the {count} starts asked for: {where}; "
            f"expected a larger grasp.friction_budget_N or a lighter object.mass_kg")
    return np.array(chosen)


HOLDING_DRAWS = 200   # batches that holding_starts draws before it gives up


def object_starts(name: str, seed: int, objects, count: int):
    """(object name, scenario, its `count` holding starts) per object, the starts seeded by
    task_seed(seed, name, object): what the experiments that plan from seeded starts loop over."""
    from drake_prepush.scenario import load_scenario

    for obj in objects:
        scenario = load_scenario(obj)
        yield obj, scenario, holding_starts(scenario, task_seed(seed, name, obj), count)


def with_pusher_friction(scenario, mu: float):
    """The scenario with every pusher's friction set to mu (contacts and normals unchanged)."""
    import dataclasses
    return scenario.with_changes(pushers=tuple(dataclasses.replace(p, friction=float(mu)) for p in scenario.pushers))


def with_weights(scenario, **weights):
    import dataclasses
    return scenario.with_changes(weights=dataclasses.replace(scenario.weights, **weights))


def plan_pushers(plan: dict) -> list:
    return [int(segment["pusher"]) for segment in plan["segments"]]


# ----------------------------------------------------------------------------- writers and readers

def prepare_out_dir(out_dir) -> Path:
    path = Path(out_dir)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"--out {str(out_dir)!r}: cannot create the folder ({error.strerror})") from None
    return path


def report_inputs(out_dir, name: str, table_from_csv: Callable) -> tuple[Path, list, list, list]:
    """What every experiment's report() starts from: (csv path, table header, table rows, CSV rows as
    dicts of strings) of out_dir/NAME.csv, the table made by the experiment's table_from_csv."""
    csv_path = prepare_out_dir(out_dir) / f"{name}.csv"
    header, table = table_from_csv(csv_path)
    return csv_path, header, table, read_results(csv_path)


def _cell(value) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return int(bool(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (list, tuple, np.ndarray)):
        return " ".join(str(_cell(v)) for v in value)
    return value


def write_csv(path: Path, rows: list[dict], columns: Sequence[str] | None = None,
              cell: Callable[[Any], Any] | None = None) -> Path:
    """Writes rows as CSV: the given columns (keys of a row not among them are left out), else every
    key of the rows in first-seen order. Cells by `cell(value)`, by default floats at full precision,
    booleans 1/0, lists space-separated, None and missing keys empty."""
    if not rows:
        raise PrepushError(f"{path}: no rows to write")
    if columns is not None:
        fields = list(columns)
    else:
        fields = list(rows[0])
        for row in rows[1:]:
            fields.extend(k for k in row if k not in fields)
    with file_io.atomic_output(path, "--out") as temporary, open(temporary, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (cell or _cell)(row.get(k, "")) for k in fields})
    return path


def read_csv(path) -> list[dict]:
    """Rows of a CSV as dicts of strings (use `number` to convert)."""
    import io
    return list(csv.DictReader(io.StringIO(file_io.read_text(path, "CSV file"), newline="")))


def number(text) -> float:
    """A CSV cell as a float ('' and 'nan' are NaN)."""
    if text is None or text == "":
        return math.nan
    return float(text)


def numbers(rows: Iterable[dict], key: str) -> np.ndarray:
    return np.array([number(r.get(key, "")) for r in rows], dtype=float)


def fmt(value: float, style: str = "e") -> str:
    """One formatting rule for every table, so tests can parse the cells back."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if style == "e":
        return f"{value:.2e}"
    if style == "s":                   # seconds
        return f"{value:.3g}"
    if style == "%":
        return f"{value:.0f}%"
    if style == "f1":
        return f"{value:.1f}"
    if style == "f2":
        return f"{value:.2f}"
    return str(value)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(str(h) for h in header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def parse_markdown_table(text: str) -> tuple[list, list]:
    """(header, rows) of the first Markdown table in `text` (cells stripped)."""
    lines = [line.strip() for line in text.splitlines()]
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    table = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        table.append([cell.strip() for cell in line.strip("|").split("|")])
    return table[0], table[2:]


COMMAND_OPTIONS = ""   # the experiment's own options (" --kinds friction --pairs 10"), set by `prepush experiment`


def command_line(name: str, quick: bool, out_dir: Path, workers: int, seed: int, backend: str = "auto",
                 address: str | None = None, resume: bool = False) -> str:
    return (f"prepush experiment {name}" + (" --quick" if quick else "") + COMMAND_OPTIONS + f" --out {out_dir}"
            + f" --workers {workers}" + (f" --seed {seed}" if seed else "")
            + (f" --backend {backend}" if backend != "auto" else "") + (f" --address {address}" if address else "")
            + (" --resume" if resume else ""))


def finish(name: str, out_dir: Path, *, quick: bool, workers: int, seed: int, began: float,
           settings: dict, notes: list, header: list, rows: list, summary: list, figure,
           code: dict | None = None, campaign: dict | None = None) -> ExperimentResult:
    """Writes NAME.md, NAME.png and NAME.json beside NAME.csv and returns the result. `campaign`: the
    run's backend, address and resume (`Run.options`), in the command and the metadata."""
    campaign = campaign or {}
    md_path, png_path, json_path = (out_dir / f"{name}.{ext}" for ext in ("md", "png", "json"))
    with file_io.atomic_output(png_path, "--out") as temporary:
        figure.savefig(temporary, dpi=100)
    import matplotlib.pyplot as plt
    plt.close(figure)
    wall = time.perf_counter() - began
    finished = _dt.datetime.now(_dt.timezone.utc)
    command = command_line(name, quick, out_dir, workers, seed, **campaign)
    settings_text = ", ".join(f"{k} = {v}" for k, v in settings.items())
    md = [f"### {name}" + (" (quick)" if quick else ""), "", markdown_table(header, rows), ""]
    md += [*summary, ""] if summary else []
    md += [f"Settings: {settings_text}.", ""]
    md += [f"- {note}" for note in notes]
    md += ["", f"Made by `{command}` on {finished:%Y-%m-%d %H:%M} UTC in {wall:.0f} s.", ""]
    file_io.write_atomic(md_path, "\n".join(md), "--out")
    meta = {"name": name, "command": command, "quick": quick, "workers": workers, "seed": seed, **campaign,
            "code": code or code_version(),
            "finished_utc": finished.isoformat(timespec="seconds"), "wall_time_s": wall,
            "load_average": list(os.getloadavg()), "cpu_count": os.cpu_count(),
            "settings": settings, "notes": notes, "summary": summary}
    file_io.write_atomic(json_path, json.dumps(meta, indent=1, default=str), "--out")
    files = {"csv": out_dir / f"{name}.csv", "md": md_path, "png": png_path, "json": json_path}
    return ExperimentResult(name=name, out_dir=out_dir, header=header, rows=rows, summary=summary, files=files)


def report_and_finish(name: str, out_dir: Path, report: Callable, *, settings: dict, workers: int,
                      **finish_args) -> ExperimentResult:
    """Builds the table, summary, notes and figure from NAME.csv with the experiment's `report`
    (the same call scripts/make_experiments_md.py makes) and writes the run's files (`finish`)."""
    header, rows, summary, notes, figure = report(out_dir, settings, workers)
    return finish(name, out_dir, settings=settings, workers=workers, notes=notes, header=header, rows=rows,
                  summary=summary, figure=figure, **finish_args)


def results(rows: Iterable[dict]) -> list[dict]:
    """The rows of a campaign's CSV whose task finished: those with an empty ``error`` cell (a failed
    task's row has only its key and its message; `Run.finish` says how many failed)."""
    return [row for row in rows if not row.get("error")]


def read_results(path) -> list[dict]:
    """results(read_csv(path)): what every table and figure is computed from."""
    return results(read_csv(path))


def task_key(*labels, task: dict) -> str:
    """A campaign key: the readable labels, then a digest of every field of the task, so a resumed
    run reuses a row only when the task (its settings, its seed, its start) is the same."""
    import hashlib
    digest = hashlib.sha1(json.dumps(task, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return "/".join([*(str(label) for label in labels), digest])


@dataclass
class Run:
    """One run of an experiment: its name, output folder, options, clock and the checkout its workers
    import (`start_run`); `campaign` runs its tasks into its CSV, `finish` writes the report's files."""

    name: str
    out_dir: Path
    quick: bool
    workers: int
    seed: int
    began: float
    code: dict
    backend: str = "auto"
    address: str | None = None
    resume: bool = False
    failed: list = field(default_factory=list)      # one line per campaign with failed tasks

    @property
    def options(self) -> dict:
        return {"backend": self.backend, "address": self.address, "resume": self.resume}

    def campaign(self, function: Callable, tasks: Sequence, key: Callable, settings: dict,
                 preload: Sequence[str] = (), columns: Sequence[str] | None = None,
                 csv_name: str | None = None) -> list[dict]:
        """run_campaign of `function` over `tasks` into csv_name.csv (default NAME.csv): the CSV's rows
        (dicts of strings, failed tasks included; `results` drops them). NAME.started.json says what
        an unfinished run is doing (scripts/make_experiments_md.py reports its CSV as PARTIAL)."""
        from drake_prepush.experiments.campaign import run_campaign

        csv_path = self.out_dir / f"{csv_name or self.name}.csv"
        started = write_started(self, settings, tasks=len(tasks), csv_name=csv_path.name)
        try:
            rows = run_campaign(function, tasks, key=key, csv_path=csv_path, columns=columns, backend=self.backend,
                                workers=self.workers, address=self.address, resume=self.resume, label=self.name,
                                preload=preload)
        except PrepushError:
            started.unlink()        # bad arguments, no cluster: nothing ran (an interrupt keeps it: partial)
            raise
        failed = len(rows) - len(results(rows))
        if failed:
            self.failed.append(f"{failed} of {len(rows)} tasks failed (their message is in the 'error' column of "
                               f"{csv_path.name}; they are left out of the table); rerun with --resume to retry them.")
        return rows

    def finish(self, report: Callable, settings: dict) -> ExperimentResult:
        """Writes the report's files from the campaign's CSV and removes NAME.started.json."""
        def with_failures(out_dir, settings, workers):
            header, rows, summary, notes, figure = report(out_dir, settings, workers)
            return header, rows, [*summary, *self.failed], notes, figure

        result = report_and_finish(self.name, self.out_dir, with_failures, settings=settings, workers=self.workers,
                                   code=self.code, quick=self.quick, seed=self.seed, began=self.began,
                                   campaign=self.options)
        (self.out_dir / f"{self.name}.started.json").unlink(missing_ok=True)
        return result


def start_run(name: str, out_dir, quick: bool, workers: int, seed: int, backend: str = "auto",
              address: str | None = None, resume: bool = False) -> Run:
    began = time.perf_counter()
    code = code_version()          # what the workers import
    return Run(name=name, out_dir=prepare_out_dir(out_dir), quick=quick, workers=workers, seed=seed,
               began=began, code=code, backend=backend, address=address, resume=resume)


def write_started(run: Run, settings: dict, *, tasks: int, csv_name: str) -> Path:
    """NAME.started.json: what a run is doing, so an interrupted run's CSV can be reported as partial."""
    path = run.out_dir / f"{run.name}.started.json"
    file_io.write_atomic(path, json.dumps({
        "name": run.name, "command": command_line(run.name, run.quick, run.out_dir, run.workers, run.seed,
                                                  **run.options),
        "quick": run.quick, "workers": run.workers, "seed": run.seed, **run.options, "settings": settings,
        "code": run.code, "tasks": tasks, "csv": csv_name,
        "started_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}, indent=1, default=str))
    return path


def code_version() -> dict:
    """The checkout the run used: HEAD and the package files modified in the working tree (other
    engineers refine the planners while experiments run, so a run records what it imported)."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--", "drake_prepush"], cwd=root,
                                capture_output=True, text=True, timeout=10).stdout.splitlines()
    except (OSError, subprocess.SubprocessError):
        return {"head": "unknown", "modified": []}
    return {"head": head, "modified": [line[3:] for line in status if line[:2].strip() == "M"]}


def new_figure(ncols: int = 3, nrows: int = 1, width_in: float = 4.2, height_in: float = 3.4):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(nrows, ncols, figsize=(width_in * ncols, height_in * nrows), squeeze=False,
                                constrained_layout=True)
    return figure, axes


def quartiles(values) -> tuple[float, float, float]:
    """(25th, 50th, 75th) percentiles of the finite values, NaN when there are none."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return math.nan, math.nan, math.nan
    q25, q50, q75 = np.percentile(values, [25, 50, 75])
    return float(q25), float(q50), float(q75)


def timed_plan_nlp(scenario, start, goal, *, steps: int, variables: str = "xi-p-P-T", **kwargs):
    """plan_nlp with its CPU time measured apart from the relaxed program's build.

    Returns (plan, info, cpu_s, build_cpu_s). The relaxed program for (scenario,
    N, variables) is built first through solve.cached_program with the options
    plan_nlp itself uses, and that CPU time is build_cpu_s (0 when cached);
    cpu_s is the process CPU time of the plan_nlp call (solves, polish, rollout,
    checks, and the build of any polish program not cached yet). CPU time,
    unlike wall time, does not grow with the load of a shared machine.
    """
    from drake_prepush import nlp as formulation, nlp as solve

    before = time.process_time()
    solve.cached_program(scenario, formulation.Options(variables=variables, num_steps=int(steps)))
    build_cpu_s = time.process_time() - before
    before = time.process_time()
    plan, info = solve.plan_nlp(scenario, start, goal, steps=steps, variables=variables, **kwargs)
    return plan, info, time.process_time() - before, build_cpu_s
