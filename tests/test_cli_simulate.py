"""`prepush simulate`: a progress line per phase on stderr, a summary, a quiet --record, and --meshcat
serving after the run until Ctrl-C."""

from __future__ import annotations

import re
import signal
import subprocess
import sys

import pytest

from drake_prepush.commands.simulate import Progress

LINE = re.compile(r"^  sim +([\d.]+) s, wall +([\d.]+) s \((?:[\d.]+x real time|starting)\): (.+)$")


def test_progress_labels():
    progress = Progress(executor=None, segment_count=3)
    assert progress.label("push 1 (floor)") == "push 2/3 (floor)"
    assert progress.label("push 1 (floor) correction 2") is None
    assert progress.label("finish (left_wall) correction 1") == "finish on left_wall"
    assert progress.label("transfer to ceiling") == "transfer to ceiling"
    assert progress.label("relax floor") is None


@pytest.mark.slow
def test_simulate_prints_each_phase_and_a_summary_and_record_is_quiet(short_sim_run):
    html, err = short_sim_run.html, short_sim_run.err
    assert short_sim_run.code == 0
    assert "listening" not in err and "http://" not in err
    lines = [LINE.match(line) for line in err.splitlines() if line.startswith("  sim")]
    assert all(lines), err
    labels = [m.group(3) for m in lines]
    assert labels == ["settle", "approach floor", "push 1/1 (floor)", "retract floor", "final hold"]
    sim_times = [float(m.group(1)) for m in lines]
    assert sim_times == sorted(sim_times) and sim_times[-1] > 0
    assert re.search(r"prepush simulate: done: sim time [\d.]+ s, wall [\d.]+ s, real-time factor [\d.]+; "
                     r"goal distance [\d.e+-]+, success at eps = 6e-03", err)
    assert html.stat().st_size > 100_000


@pytest.mark.slow
def test_simulate_meshcat_keeps_serving_until_interrupted(tmp_path, short_sim_plan):
    run = subprocess.Popen([sys.executable, "-m", "drake_prepush.cli", "simulate", str(short_sim_plan), "--meshcat",
                            "--log", str(tmp_path / "log.json")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        seen = []
        while not seen or "Ctrl-C" not in seen[-1]:
            line = run.stderr.readline()
            assert line, "simulate ended without serving: " + "".join(seen)
            seen.append(line)
        assert any("the view stays open" in line for line in seen)
        assert run.poll() is None                     # still serving after the run
        run.send_signal(signal.SIGINT)
        out, _ = run.communicate(timeout=30)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0 and "success at eps = 6e-03: yes" in out
    assert out.count("meshcat: http://") == 1
