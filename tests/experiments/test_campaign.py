"""experiments.campaign: the same table from every backend, rows saved as they finish, resume, failures."""

from __future__ import annotations

import csv
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from drake_prepush.errors import InputError
from drake_prepush.experiments import campaign
from drake_prepush.experiments.campaign import ClusterUnavailable, run_campaign

COUNT = 8


def toy_task(task: tuple) -> dict:
    """A cheap seeded task. It leaves a file per call in its folder (so tests count calls), raises
    ValueError while a file ``fail-INDEX`` exists, and KeyboardInterrupt (a Ctrl-C) while ``stop-INDEX`` does."""
    folder, index = Path(task[0]), int(task[1])
    (folder / f"call-{index}-{uuid.uuid4().hex}").touch()
    if (folder / f"fail-{index}").exists():
        raise ValueError(f"task {index} failed\non purpose")
    if (folder / f"stop-{index}").exists():
        raise KeyboardInterrupt
    rng = np.random.default_rng(np.random.SeedSequence([7, index]))
    row = {"index": index, "draw": float(rng.normal()), "pair": [index, index * index], "ok": index % 2 == 0}
    if index == COUNT // 2:
        row["extra"] = "late column"   # a column the first rows do not have
    return row


def toy_key(task: tuple) -> str:
    return f"toy-{task[1]}"


def tasks_in(folder: Path, count: int = COUNT) -> list:
    folder.mkdir(parents=True, exist_ok=True)
    return [(str(folder), index) for index in range(count)]


def calls(folder: Path) -> dict:
    """index -> how many times toy_task ran for it."""
    counts: dict = {}
    for path in folder.glob("call-*"):
        index = int(path.name.split("-")[1])
        counts[index] = counts.get(index, 0) + 1
    return counts


def table(path: Path) -> list[list[str]]:
    """The CSV as rows of cells, after checking it is rectangular."""
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    assert all(len(row) == len(rows[0]) for row in rows), f"{path} is not rectangular"
    return rows


def campaign_in(folder: Path, backend: str, count: int = COUNT, **options) -> list[dict]:
    return run_campaign(toy_task, tasks_in(folder, count), key=toy_key, csv_path=folder / "toy.csv",
                        backend=backend, workers=2, label="toy", **options)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> list[list[str]]:
    """The table of an uninterrupted serial campaign."""
    folder = tmp_path_factory.mktemp("reference")
    rows = campaign_in(folder, "serial")
    assert [row["task"] for row in rows] == [f"toy-{i}" for i in range(COUNT)]
    assert calls(folder) == {i: 1 for i in range(COUNT)}
    return table(folder / "toy.csv")


def test_serial_table_is_in_task_order_with_every_column(reference):
    header, *rows = reference
    assert header[:2] == ["task", "index"] and "extra" in header and "error" not in header
    assert [row[1] for row in rows] == [str(i) for i in range(COUNT)]
    extra = header.index("extra")
    assert [row[extra] for row in rows] == ["late column" if i == COUNT // 2 else "" for i in range(COUNT)]
    assert rows[3][header.index("pair")] == "3 9" and rows[3][header.index("ok")] == "0"


def test_process_backend_gives_the_serial_table(tmp_path, reference):
    rows = campaign_in(tmp_path, "process")
    assert table(tmp_path / "toy.csv") == reference
    assert [list(row.values()) for row in rows] == reference[1:]


def test_columns_fix_the_order_of_the_first_columns(tmp_path):
    campaign_in(tmp_path, "serial", count=3, columns=["draw", "index"])
    assert table(tmp_path / "toy.csv")[0] == ["task", "draw", "index", "pair", "ok"]


def test_serial_campaign_interrupted_then_resumed_gives_the_same_table(tmp_path, reference):
    (tmp_path / "stop-5").touch()
    with pytest.raises(KeyboardInterrupt):
        campaign_in(tmp_path, "serial")
    partial = table(tmp_path / "toy.csv")
    assert [row[0] for row in partial[1:]] == [f"toy-{i}" for i in range(5)]   # every finished row kept
    (tmp_path / "stop-5").unlink()
    campaign_in(tmp_path, "serial", resume=True)
    assert table(tmp_path / "toy.csv") == reference
    assert calls(tmp_path) == {i: 2 if i == 5 else 1 for i in range(COUNT)}


@pytest.mark.slow
def test_process_campaign_interrupted_then_resumed_reruns_only_unfinished_tasks(tmp_path, reference):
    (tmp_path / "stop-5").touch()
    with pytest.raises(KeyboardInterrupt):
        campaign_in(tmp_path, "process")
    finished = [row[0] for row in table(tmp_path / "toy.csv")[1:]]
    assert "toy-5" not in finished and len(set(finished)) == len(finished)
    (tmp_path / "stop-5").unlink()
    campaign_in(tmp_path, "process", resume=True)
    assert table(tmp_path / "toy.csv") == reference
    counts = calls(tmp_path)
    assert all(counts[int(name.split("-")[1])] == 1 for name in finished)
    assert set(counts) == set(range(COUNT))


def test_a_failed_task_is_recorded_then_rerun_on_resume(tmp_path, reference):
    (tmp_path / "fail-2").touch()
    rows = campaign_in(tmp_path, "serial")
    header = table(tmp_path / "toy.csv")[0]
    assert header[-1] == "error"
    assert rows[2]["error"] == "ValueError: task 2 failed on purpose" and rows[2]["draw"] == ""
    assert all(row["error"] == "" and row["draw"] for i, row in enumerate(rows) if i != 2)
    (tmp_path / "fail-2").unlink()
    campaign_in(tmp_path, "serial", resume=True)
    assert table(tmp_path / "toy.csv") == reference                    # the error column is gone
    assert calls(tmp_path) == {i: 2 if i == 2 else 1 for i in range(COUNT)}


def test_resume_without_a_csv_runs_everything_and_a_fresh_run_replaces_the_csv(tmp_path, reference):
    campaign_in(tmp_path, "serial", resume=True)
    assert table(tmp_path / "toy.csv") == reference
    campaign_in(tmp_path, "serial", count=2)
    assert len(table(tmp_path / "toy.csv")) == 3
    assert calls(tmp_path) == {i: 2 if i < 2 else 1 for i in range(COUNT)}


def test_missing_ray_is_one_clear_error_and_auto_falls_back_to_processes(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)        # `import ray` now raises ImportError
    assert not campaign.ray_available()
    with pytest.raises(ClusterUnavailable, match=r"--backend ray: Ray is not installed; .*pip install '\.\[cluster\]'"):
        campaign_in(tmp_path, "ray")
    assert campaign._choose_backend("auto", 2) == "process"
    assert campaign._choose_backend("auto", 1) == "serial"


@pytest.mark.parametrize("options, message", [
    ({"backend": "gpu"}, r"--backend 'gpu': expected one of auto, ray, process, serial"),
    ({"backend": "serial", "workers": 0}, r"--workers 0: expected a positive integer"),
])
def test_bad_arguments_name_the_field(tmp_path, options, message):
    with pytest.raises(InputError, match=message):
        run_campaign(toy_task, tasks_in(tmp_path), key=toy_key, csv_path=tmp_path / "toy.csv", **options)


def test_duplicate_task_keys_are_refused(tmp_path):
    with pytest.raises(InputError, match=r"task key 'toy-0': used by two tasks"):
        run_campaign(toy_task, tasks_in(tmp_path) * 2, key=toy_key, csv_path=tmp_path / "toy.csv", backend="serial")


# ----------------------------------------------------------------------------- Ray

@pytest.fixture(scope="module")
def ray_runtime():
    """One local Ray runtime for the module (starting one takes seconds): run_campaign joins it."""
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install '.[cluster]')")
    # Ray's workers import a task's module by name, and pytest imports this file from a path they do
    # not have: send its functions by value (the experiments' tasks live in the installed package).
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_backend_gives_the_serial_table_and_leaves_a_runtime_it_did_not_start(tmp_path, reference, ray_runtime):
    campaign_in(tmp_path, "ray")
    assert table(tmp_path / "toy.csv") == reference
    assert ray_runtime.is_initialized()


@pytest.mark.slow
def test_ray_campaign_resumed_after_a_partial_run_gives_the_same_table(tmp_path, reference, ray_runtime):
    (tmp_path / "fail-6").touch()
    campaign_in(tmp_path, "ray", count=COUNT - 1)      # as if interrupted: task 7 never ran, task 6 failed
    (tmp_path / "fail-6").unlink()
    campaign_in(tmp_path, "ray", resume=True)
    assert table(tmp_path / "toy.csv") == reference
    assert calls(tmp_path) == {i: 2 if i == 6 else 1 for i in range(COUNT)}


def test_an_address_where_no_cluster_listens_fails_at_once():
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install '.[cluster]')")
    import socket
    with socket.socket() as probe:          # a port that was free a moment ago: nobody listens there
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(ClusterUnavailable, match=rf"--address '127.0.0.1:{port}': no Ray cluster answers there"):
        campaign._start_ray(ray, 2, f"127.0.0.1:{port}")


def test_resume_refuses_a_csv_that_is_not_a_campaigns(tmp_path):
    (tmp_path / "toy.csv").write_text("index,draw\n0,1.5\n")
    with pytest.raises(InputError, match=r"--resume: .*toy.csv has no 'task' column"):
        campaign_in(tmp_path, "serial", resume=True)
