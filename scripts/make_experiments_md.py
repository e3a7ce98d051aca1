"""Regenerate EXPERIMENTS.md from the outputs of `prepush experiment ...` runs. Never edit it by hand.

For every experiment whose NAME.json (written at the end of a run) is in --runs,
it recomputes the table, the summary and the figure from the run's CSV with the
experiment module's `report` (so the Markdown cannot disagree with the CSV),
copies the CSV(s) and the figure into --figures (figures only when smaller than
--max-figure-kb), and writes one section per experiment with the command that
made it, its date, wall time, the code version it ran on, the table and the
figure. Experiments without a finished run are listed as not run, with the
last line of NAME.log when there is one.

  python scripts/make_experiments_md.py --runs /tmp/experiments_full
  python scripts/make_experiments_md.py --runs docs/experiments     # from the committed copies
  python scripts/make_experiments_md.py --runs /tmp/exp_quick --out /tmp/EXPERIMENTS.md --figures /tmp/figs
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import json
import os
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

SECTIONS = [
    ("budget", "Goal distance vs computational budget ([P] Fig. 5)"),
    ("variables", "Variable sets: solve time and objective ([P] Table I)"),
    ("switching", "Switch reduction by the KL cost vs pusher friction ([P] Fig. 6)"),
    ("exact", "Exact program (branch-and-bound, SCIP) vs the relaxation (beyond [P])"),
    ("scaling", "NLP scaling in N and in the number of pushers (beyond [P])"),
    ("simulation", "Execution on the simulated Panda ([P] Sec. VI-B)"),
    ("robustness", "Execution under model mismatch: open loop, corrections, re-planning (issue 15)"),
]


def _relative(path: Path, base: Path) -> str:
    return os.path.relpath(path, base)


def _copy(source: Path, target: Path) -> None:
    if source.resolve() != target.resolve():
        shutil.copy(source, target)


def section(name: str, title: str, runs: Path, figures: Path, out: Path, max_figure_kb: float) -> list[str]:
    from drake_prepush.experiments import common

    lines = [f"## {title}", ""]
    meta_path = runs / f"{name}.json"
    # A run under way or interrupted: its NAME.started.json (removed when it finishes), or the
    # NAME.partial.csv of the runs before campaigns.
    if (runs / f"{name}.started.json").is_file() or (not meta_path.is_file()
                                                     and (runs / f"{name}.partial.csv").is_file()):
        return partial_section(name, title, runs, figures, out, max_figure_kb)
    if not meta_path.is_file():
        log = runs / f"{name}.log"
        last = ""
        if log.is_file():
            text = [line for line in log.read_text().splitlines() if line.strip()]
            last = text[-1] if text else ""
        lines += [f"Not run in {runs}." + (f" Last log line: `{last}`" if last else ""), ""]
        return lines
    meta = json.loads(meta_path.read_text())
    # A finished run replaces what an earlier generation copied from its partial CSV.
    (figures / f"{name}.partial.csv").unlink(missing_ok=True)
    module = importlib.import_module(f"drake_prepush.experiments.{name}")
    header, rows, summary, notes, figure = module.report(runs, meta["settings"], meta["workers"])
    png = runs / f"{name}.png"
    figure.savefig(png, dpi=100)
    import matplotlib.pyplot as plt
    plt.close(figure)
    figures.mkdir(parents=True, exist_ok=True)
    copied = []
    for csv_file in sorted(runs.glob(f"{name}*.csv")):
        if csv_file.name.startswith(name + ".") or csv_file.name.startswith(name + "_"):
            _copy(csv_file, figures / csv_file.name)
            copied.append(figures / csv_file.name)
    # With the metadata beside the CSVs, --runs docs/experiments regenerates this file from a checkout.
    _copy(meta_path, figures / meta_path.name)
    code = meta.get("code", {})
    code_text = f"HEAD {code.get('head', 'unknown')}"
    if code.get("modified"):
        code_text += " with uncommitted changes to " + ", ".join(code["modified"])
    lines += [f"Command: `{meta['command']}` (finished {meta['finished_utc']}, {meta['wall_time_s']:.0f} s wall, "
              f"{meta['workers']} workers, load average at the end {', '.join(f'{x:.1f}' for x in meta['load_average'])} "
              f"on {meta['cpu_count']} cores; code: {code_text}).", ""]
    lines += [common.markdown_table(header, rows), ""]
    lines += summary + ([""] if summary else [])
    settings = ", ".join(f"{k} = {v}" for k, v in meta["settings"].items())
    lines += [f"Settings: {settings}.", ""] + [f"- {note}" for note in notes] + [""]
    lines += ["Raw data: " + ", ".join(f"[{p.name}]({_relative(p, out.parent)})" for p in copied) + ".", ""]
    size_kb = png.stat().st_size / 1024
    if size_kb <= max_figure_kb:
        target = figures / png.name
        _copy(png, target)
        lines += [f"![{name}]({_relative(target, out.parent)})", ""]
    else:
        lines += [f"(Figure {png} is {size_kb:.0f} KB, over the {max_figure_kb:g} KB limit, so it is not copied.)", ""]
    return lines


def partial_section(name: str, title: str, runs: Path, figures: Path, out: Path, max_figure_kb: float) -> list[str]:
    """A run that has not finished: the table of the tasks it finished (its campaign CSV, or NAME.partial.csv
    of an older run), marked PARTIAL."""
    from drake_prepush.experiments import common

    module = importlib.import_module(f"drake_prepush.experiments.{name}")
    started = runs / f"{name}.started.json"
    if started.is_file():
        meta = json.loads(started.read_text())
        origin = f"`{meta['command']}` (started {meta['started_utc']})"
        settings, workers, total = meta["settings"], meta["workers"], meta["tasks"]
        source, csv_name = runs / meta.get("csv", f"{name}.partial.csv"), meta.get("csv", f"{name}.csv")
    else:
        # Runs started before NAME.started.json existed: the full run's default settings.
        settings = module.settings_for(False)
        origin, workers, total = f"`prepush experiment {name} --out {runs}` (full-run defaults)", 2, None
        source, csv_name = runs / f"{name}.partial.csv", f"{name}.csv"
    partial_dir = runs / f"{name}_partial"
    partial_dir.mkdir(exist_ok=True)
    shutil.copy(source, partial_dir / csv_name)
    done = len(common.read_results(partial_dir / csv_name))
    header, rows, summary, notes, figure = module.report(partial_dir, settings, workers)
    png = figures / f"{name}.png"
    figures.mkdir(parents=True, exist_ok=True)
    figure.savefig(png, dpi=100)
    import matplotlib.pyplot as plt
    plt.close(figure)
    shutil.copy(partial_dir / csv_name, figures / f"{name}.partial.csv")
    lines = [f"## {title}", "",
             f"**PARTIAL**: {origin} had not finished when this file was generated: {done}"
             + (f" of {total}" if total else "")
             + f" tasks done ({name}.partial.csv); the table covers those tasks only.",
             "",
             common.markdown_table(header, rows), ""] + summary + [""]
    lines += [f"Settings: {', '.join(f'{k} = {v}' for k, v in settings.items())}.", ""]
    lines += [f"- {note}" for note in notes] + [""]
    lines += [f"Raw data: [{name}.partial.csv]({_relative(figures / f'{name}.partial.csv', out.parent)}).", ""]
    if png.stat().st_size / 1024 <= max_figure_kb:
        lines += [f"![{name}]({_relative(png, out.parent)})", ""]
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", required=True, type=Path, help="folder the experiments wrote into (--out)")
    parser.add_argument("--out", type=Path, default=REPO / "EXPERIMENTS.md", help="Markdown file (default EXPERIMENTS.md)")
    parser.add_argument("--figures", type=Path, default=REPO / "docs" / "experiments",
                        help="where figures and CSVs are copied (default docs/experiments)")
    parser.add_argument("--max-figure-kb", type=float, default=300.0, help="largest figure copied (default 300 KB)")
    args = parser.parse_args(argv)
    if not args.runs.is_dir():
        parser.error(f"--runs {args.runs}: not a folder")
    out = args.out.resolve()
    figures = args.figures.resolve()
    now = dt.datetime.now(dt.timezone.utc)
    command = "python scripts/make_experiments_md.py " + " ".join(argv if argv is not None else sys.argv[1:])
    lines = ["# Experiments", "",
             f"Generated by `{command.strip()}` on {now:%Y-%m-%d %H:%M} UTC from the runs in `{args.runs}`; "
             "do not edit by hand. Every table is recomputed from the CSV next to it; each section names the "
             "command that produced its data. [P] is Perugini et al., \"Probabilistic Prehensile Pushing\".", "",
             "All runs were made on a 2-core machine shared with other jobs (see the load averages): wall-clock "
             "times are inflated by the load, CPU times (where given) are not.", ""]
    for name, title in SECTIONS:
        lines += section(name, title, args.runs, figures, out, args.max_figure_kb)
    out.write_text("\n".join(lines))
    print(f"wrote {out} and {figures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
