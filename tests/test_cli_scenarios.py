"""`prepush scenarios`: the list, --copy-to (and its refusal to overwrite), and off-object messages."""

from __future__ import annotations

import pytest

from drake_prepush.cli import main
from drake_prepush.scenario import bundled_scenarios, load_scenario


def test_list_has_every_bundled_scenario_with_its_description(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "object", "pushers", "description"]
    rows = {line.split()[0]: line for line in lines[1:]}
    assert sorted(rows) == bundled_scenarios()
    for name, line in rows.items():
        scenario = load_scenario(name)
        assert scenario.description and scenario.description in line, name
        assert ", ".join(p.name for p in scenario.pushers) in line
        assert ("non-convex" in line) == (not scenario.object.is_convex)


def test_copy_to_makes_a_loadable_scenario_and_refuses_to_overwrite(tmp_path, capsys):
    target = tmp_path / "mine.yaml"
    assert main(["scenarios", "t_shape", "--copy-to", str(target)]) == 0
    copied, bundled = load_scenario(target).to_dict(), load_scenario("t_shape").to_dict()
    assert copied.pop("name") == "mine" and bundled.pop("name") == "t_shape"   # its own name: see check
    assert copied == bundled
    target.write_text("# edited\n" + target.read_text())
    edited = target.read_text()
    capsys.readouterr()
    assert main(["scenarios", "t_shape", "--copy-to", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--force" in err and str(target) in err
    assert target.read_text() == edited
    assert main(["scenarios", "square", "--copy-to", str(target), "--force"]) == 0
    assert load_scenario(target).name == "mine"
    assert main(["scenarios", "square", "--copy-to", str(tmp_path / "square.yaml")]) == 0
    assert load_scenario(tmp_path / "square.yaml").name == "square_copy"
    assert main(["scenarios", "square", "--copy-to", str(tmp_path / "my plate.yaml")]) == 0
    assert load_scenario(tmp_path / "my plate.yaml").name == "my plate"


@pytest.mark.parametrize("args, message", [
    (["nowhere"], "scenario 'nowhere': expected one of"),
    (["--copy-to", "x.yaml"], "expected a scenario NAME"),
])
def test_bad_names_exit_2(args, message, capsys):
    assert main(["scenarios", *args]) == 2
    assert message in capsys.readouterr().err


def test_off_object_message_names_the_real_region_not_the_bounding_box(capsys):
    # (0.03, 0.03) is inside the T's bounding box but 25 mm above its stem's pad region (z <= 0.005).
    assert main(["cones", "--scenario", "t_shape", "--pad", "0.03,0.03"]) == 2
    err = capsys.readouterr().err
    assert "25 mm outside the pad region" in err and "nearest point of the region is (0.03, 0.005) m" in err
    assert main(["plan", "--scenario", "t_shape", "--start", "0.03,0.03,0"]) == 2
    err = capsys.readouterr().err
    assert "--start" in err and "25 mm outside the pad region" in err and "x in [" not in err
