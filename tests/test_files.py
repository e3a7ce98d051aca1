"""drake_prepush.files (the input and output boundary) and the scenario semantics it serves."""

from __future__ import annotations

import copy
import os
import stat

import numpy as np
import pytest

from drake_prepush import files
from drake_prepush.errors import ScenarioError
from drake_prepush.scenario import load_scenario, scenario_from_dict
from drake_prepush.validation import check_pieces_cover


def test_quote_is_short_for_huge_and_shared_values():
    shared = [0] * 10
    for _ in range(30):                       # 10**30 leaves if expanded
        shared = [shared] * 10
    for value in (shared, list(range(10 ** 6)), "x" * 10 ** 6, 10 ** 5000, np.zeros((1000, 1000))):
        assert len(files.quote(value)) <= files.QUOTE_CHARS
    assert files.quote([1.5, "a"]) == "[1.5, 'a']"
    assert "5001 digits" in files.quote(10 ** 5000)


def test_read_text_accepts_utf8_with_bom_and_names_the_offset_of_a_bad_byte(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_bytes(b"\xef\xbb\xbfname: caf\xc3\xa9\n")
    assert files.read_text(path) == "name: caf\u00e9\n"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(files.FileError, match=r"not UTF-8 text \(byte 0xe9 at offset 9"):
        files.read_text(path, "scenario file")


def test_size_limit_is_checked_before_reading(tmp_path):
    path = tmp_path / "big.json"
    path.write_bytes(b" " * 2049)
    with pytest.raises(files.FileError, match="2049 bytes, larger than the limit of 2048 bytes"):
        files.read_json(path, "plan file", limit=2048)


def test_small_aliases_are_fine_and_numbers_are_checked_with_their_field_path():
    text = "a: &p {normal: [0, 1]}\nb: [*p, *p]\n"
    assert files.parse_yaml(text, "t.yaml") == {"a": {"normal": [0, 1]}, "b": [{"normal": [0, 1]}] * 2}
    with pytest.raises(files.FileError, match=r"field 'pushers\[1\]\.normal\[0\]' = inf"):
        files.parse_yaml("pushers: [{normal: [0, 1]}, {normal: [.inf, 0]}]\n", "t.yaml")
    with pytest.raises(files.FileError, match=r"field 'x\[0\]' = <integer of 400 digits>: expected a number within"):
        files.parse_json('{"x": [' + "9" * 400 + "]}", "t.json")


def test_nesting_at_the_limit_passes_and_one_deeper_fails():
    limit = files.MAX_DEPTH
    assert files.parse_json("[" * limit + "]" * limit, "t.json") is not None
    with pytest.raises(files.FileError, match=f"nests {limit + 1} levels deep"):
        files.parse_json("[" * (limit + 1) + "]" * (limit + 1), "t.json")
    assert files.parse_yaml("[" * limit + "]" * limit, "t.yaml") is not None
    with pytest.raises(files.FileError, match="more than 64 levels deep"):
        files.parse_yaml("[" * (limit + 1) + "]" * (limit + 1), "t.yaml")
    # Brackets inside JSON strings are not nesting.
    assert files.parse_json('{"s": "' + "[" * 1000 + '"}', "t.json") == {"s": "[" * 1000}


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_write_atomic_respects_the_umask_and_leaves_no_temporary(tmp_path, mask):
    previous = os.umask(mask)
    try:
        path = files.write_atomic(tmp_path / "plan.json", "{}\n")
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
    assert path.read_text() == "{}\n"


def test_a_failed_rename_saves_the_result_and_says_where(tmp_path, monkeypatch):
    def refuse(source, target):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(files.FileError, match=r"No space left on device\); the result was saved to ") as error:
        files.write_atomic(tmp_path / "plan.json", "the result\n", "--out")
    saved = str(error.value).rsplit("saved to ", 1)[1]
    try:
        with open(saved) as stream:
            assert stream.read() == "the result\n"
    finally:
        os.unlink(saved)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_nothing_behind(tmp_path):
    with pytest.raises(RuntimeError):
        with files.atomic_output(tmp_path / "plot.png") as temporary:
            temporary.write_bytes(b"half")
            raise RuntimeError("savefig failed")
    assert list(tmp_path.iterdir()) == []


def test_check_writable_and_check_folder(tmp_path):
    (tmp_path / "afile").write_text("x")
    assert files.check_writable(tmp_path / "ok.png", "--plot", files.PLOT_SUFFIXES) == tmp_path / "ok.png"
    for path, message in ((tmp_path, "is a directory"), (tmp_path / "no" / "p.json", "does not exist"),
                          (tmp_path / "afile" / "p.json", "is a file, not a folder"), ("", "expected a file path")):
        with pytest.raises(files.FileError, match=message):
            files.check_writable(path, "--out")
    with pytest.raises(files.FileError, match=r"ending in \.png, \.pdf, \.svg"):
        files.check_writable(tmp_path / "p.jpg", "--plot", files.PLOT_SUFFIXES)
    assert files.check_folder(tmp_path / "new" / "deeper", "--out").is_dir()
    with pytest.raises(files.FileError, match="is a file, expected a folder"):
        files.check_folder(tmp_path / "afile", "--out")
    assert list(tmp_path.glob("**/.prepush-probe-*")) == []


def _l_pieces(scale: float):
    l_shape = load_scenario("l_shape")
    return l_shape.object.vertices * scale, [piece * scale for piece in l_shape.object.pieces]


@pytest.mark.parametrize("scale", [1e-3, 1.0, 100.0])
def test_pieces_tolerance_scales_with_the_object(scale):
    vertices, pieces = _l_pieces(scale)
    check_pieces_cover("t", vertices, pieces)                       # its own decomposition
    shifted = [pieces[0], pieces[1] + np.array([1e-3 * scale, 0.0])]  # 0.1% of the size
    with pytest.raises(ScenarioError, match="outside|overlap|cover"):
        check_pieces_cover("t", vertices, shifted)


def test_another_decomposition_of_the_l_is_a_cover():
    vertices, _ = _l_pieces(1.0)
    arm = np.array([[-0.05, -0.02], [-0.02, -0.02], [-0.02, 0.05], [-0.05, 0.05]])
    foot = np.array([[-0.05, -0.05], [0.05, -0.05], [0.05, -0.02], [-0.05, -0.02]])
    check_pieces_cover("t", vertices, [arm, foot])
    with pytest.raises(ScenarioError, match=r"cover the object .*% of its area, is in no piece"):
        check_pieces_cover("t", vertices, [foot])
    with pytest.raises(ScenarioError, match=r"pieces\[0\] and pieces\[1\] overlap"):
        check_pieces_cover("t", vertices, [foot, foot])


def test_an_overlap_among_many_pieces_is_found_and_named_by_its_first_pair():
    square = np.array([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]])
    slabs = [np.array([[x, 0], [x + 0.002, 0], [x + 0.002, 0.1], [x, 0.1]]) for x in np.arange(50) * 0.002]
    check_pieces_cover("t", square, slabs)                                       # 50 slabs: a cover
    with pytest.raises(ScenarioError, match=r"pieces\[3\] and pieces\[50\] overlap"):
        check_pieces_cover("t", square, slabs + [slabs[3] + [0.0005, 0.0]])      # overlaps slabs 3 and 4


@pytest.mark.parametrize("key", ["lambda_s", "lambda_theta"])
@pytest.mark.parametrize("value", [0.0, -0.5])
def test_goal_weights_must_be_positive(key, value):
    data = copy.deepcopy(load_scenario("square").to_dict())
    data["weights"][key] = value
    with pytest.raises(ScenarioError, match=f"field 'weights.{key}' = {value}: expected a positive number in 1/"):
        scenario_from_dict(data, "t")


def test_pieces_and_centre_of_mass_left_from_other_vertices_say_they_can_be_left_out():
    # A user copies a bundled file and scales its vertices: the copied pieces and centre of mass go stale.
    data = load_scenario("l_shape").to_dict()
    data["object"]["vertices"] = [[2 * x, 2 * z] for x, z in data["object"]["vertices"]]
    for end in ("start", "goal"):
        x, z, theta = data["problem"][end]
        data["problem"][end] = [2 * x, 2 * z, theta]
    with pytest.raises(ScenarioError, match=r"object\.pieces.*; or leave object\.pieces out to have them computed"):
        scenario_from_dict(copy.deepcopy(data), "scaled")
    del data["object"]["pieces"]
    data["object"]["center_of_mass"] = [0.2, 0.0]
    with pytest.raises(ScenarioError, match=r"object\.center_of_mass.*; or leave object\.center_of_mass out"):
        scenario_from_dict(copy.deepcopy(data), "scaled")
    del data["object"]["center_of_mass"]
    scaled = scenario_from_dict(data, "scaled")
    np.testing.assert_allclose(scaled.object.center_of_mass, 2 * load_scenario("l_shape").object.center_of_mass)
