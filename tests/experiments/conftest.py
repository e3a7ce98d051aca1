"""Runs shared by the experiment tests: each made once per session."""

from __future__ import annotations

import pytest

SWITCHING_OBJECTS = ["square", "t_shape"]


@pytest.fixture(scope="session")
def switching_quick(tmp_path_factory):
    """`prepush experiment switching --quick --objects square,t_shape` (8 tasks), run once in this
    process: read by test_switching_quick, by test_make_experiments_md and, as the uninterrupted
    table, by the Ray interrupt-and-resume test. Its folder is the result's files' folder."""
    from drake_prepush.experiments.switching import run_switching

    return run_switching(tmp_path_factory.mktemp("switching_quick"), quick=True, workers=1, backend="serial",
                         objects=SWITCHING_OBJECTS)
