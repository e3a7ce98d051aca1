"""The plan plot and the Meshcat plan scene: what they draw, checked on the drawn objects."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest

from drake_prepush import geometry
from drake_prepush.cli import main
from drake_prepush.plan import write_plan
from drake_prepush.scenario import scenario_from_dict
from drake_prepush.views import SHORT_SEGMENT_M, contact_edges, pad_tick, plan_figure
from tests.systems.sim_plans import handmade_plan

# A U standing on its base: the ceiling touches the tops of both arms, not the notch between them.
U_VERTICES = [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [0.02, 0.05], [0.02, -0.01], [-0.02, -0.01],
              [-0.02, 0.05], [-0.05, 0.05]]


@pytest.fixture(scope="module")
def u_shape(square):
    data = square.to_dict()
    data["name"] = "u_shape"
    data["object"] = {"vertices": U_VERTICES, "mass_kg": 0.5, "thickness_m": 0.02}
    data["problem"]["start"], data["problem"]["goal"] = [0.0, -0.03, 0.0], [0.0, -0.035, 0.0]
    return scenario_from_dict(data, "u_shape (test)")


@pytest.fixture(scope="module")
def plan_with_short_segment(square):
    # A 3 mm floor push, then a 0.4 mm push on the left wall: the second is too short to see as a line.
    return handmade_plan(square, [0.0, 0.0, 0.0], [("floor", 0.003, 0.3, 0.0, 0.05), ("left_wall", 0.0004, 0.2, 0.0, 0.0)])


def test_contact_edges_lie_on_the_object_and_skip_the_notch(u_shape):
    ceiling = u_shape.pushers[u_shape.pusher_index("ceiling")]
    edges = contact_edges(u_shape.object.vertices, ceiling)
    assert len(edges) == 2                                   # the two arm tops
    for edge in edges:
        samples = edge[0] + np.linspace(0, 1, 11)[:, None] * (edge[1] - edge[0])
        assert np.all(geometry.distance_to_boundary(u_shape.object.vertices, samples) < 1e-12)
    ends = np.vstack(edges)
    for contact in ceiling.contacts:                         # the mechanics' contact points are among them
        assert np.min(np.linalg.norm(ends - contact, axis=1)) < 1e-12
    notch_middle = np.array([0.0, 0.05])
    assert all(np.min(np.abs(edge[:, 0])) >= 0.02 - 1e-12 for edge in edges), notch_middle


def test_pad_tick_turns_counter_clockwise():
    assert np.allclose(pad_tick([0.0, 0.0, 0.0], 1.0)[1], [0.0, 1.0])
    assert np.allclose(pad_tick([0.0, 0.0, np.pi / 2], 1.0)[1], [-1.0, 0.0])   # +z turned CCW -> -x


def test_plan_figure_legend_outside_footprints_and_short_marker(plan_with_short_segment, square):
    fig = plan_figure(plan_with_short_segment, square)
    fig.canvas.draw()
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    legend, frame = ax.get_legend().get_window_extent(renderer), ax.get_window_extent(renderer)
    assert legend.x0 >= frame.x1                            # right of the axes: it covers nothing
    circles = [p for p in ax.patches if type(p).__name__ == "Circle"]
    assert len(circles) == len(plan_with_short_segment["states"])
    assert all(abs(c.get_radius() - square.grasp.pad_radius_m * 1e3) < 1e-9 for c in circles)
    labels = [line.get_label() for line in ax.lines]
    assert sum(label.startswith("short segment") for label in labels) == 1
    travels = [np.hypot(*np.subtract(s["end_state"][:2], s["start_state"][:2])) for s in plan_with_short_segment["segments"]]
    assert sum(t < SHORT_SEGMENT_M for t in travels) == 1
    assert sum(label.startswith("pad orientation") for label in labels) == 1


def test_plan_figure_draws_the_u_ceiling_contact_in_two_pieces(u_shape):
    plan = handmade_plan(u_shape, [0.0, -0.03, 0.0], [("floor", 0.002, 0.3, 0.0, 0.0)])
    fig = plan_figure(plan, u_shape)
    colour_lines = [line for line in fig.axes[0].lines if line.get_linewidth() == 5]
    pieces = [np.column_stack(line.get_data()) for line in colour_lines]
    ceiling = [p for p in pieces if np.allclose(p[:, 1], 50.0)]
    assert len(ceiling) == 2 and all(np.min(np.abs(p[:, 0])) >= 20 - 1e-9 for p in ceiling)


def scene_names(html: str) -> str:
    """The text of every base64 payload Meshcat embeds in a recorded HTML (its scene commands)."""
    blobs = re.findall(r"base64,([A-Za-z0-9+/=]+)", html)
    return b"".join(base64.b64decode(blob) for blob in blobs).decode("latin-1")


def test_view_record_writes_the_scene_atomically_and_quietly(tmp_path, plan_with_short_segment, capfd):
    plan_path = tmp_path / "plan.json"
    write_plan(plan_with_short_segment, plan_path)
    html = tmp_path / "out" / "view.html"
    assert main(["view", str(plan_path), "--record", str(html)]) == 2      # a missing folder: refused first
    assert "--record" in capfd.readouterr().err and not html.parent.exists()
    html.parent.mkdir()
    assert main(["view", str(plan_path), "--record", str(html), "--cones"]) == 0
    printed = capfd.readouterr()
    assert "listening" not in printed.err + printed.out and f"wrote {html}" in printed.out
    assert sorted(p.name for p in html.parent.iterdir()) == ["view.html"]     # no temporary left behind
    payload = scene_names(html.read_text())
    for name in ("/plan/path/segment_00_floor", "/plan/path/segment_01_left_wall", "/plan/short/segment_01_left_wall",
                 "/plan/footprints/state_02", "/plan/active_contact/left_wall", "/plan/pad", "/plan/cones/state_00",
                 "/plan/goal", "/plan/object/outline", "set_animation"):
        assert name in payload, name
    assert "/plan/short/segment_00_floor" not in payload


def test_view_of_a_bad_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "drake_prepush.plan/1"}')
    assert main(["view", str(bad), "--record", str(tmp_path / "v.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "field 'scenario'" in err
    assert not (tmp_path / "v.html").exists()


def test_plan_scene_timeline_and_pad_pose(plan_with_short_segment):
    from drake_prepush.systems.plan_scene import MIN_SEGMENT_S, pad_pose, timeline
    spans = timeline(plan_with_short_segment)
    for (t0, length), segment in zip(spans, plan_with_short_segment["segments"]):
        assert length == max(segment["duration_s"], MIN_SEGMENT_S)
    assert all(abs(a[0] + a[1] - b[0]) < 1e-12 for a, b in zip(spans[:-1], spans[1:]))
    pose = pad_pose([0.01, 0.02, 0.3])
    tick_world = pose.rotation().matrix() @ [0.0, 0.0, 1.0]
    assert np.allclose(pose.translation(), [0.01, 0.0, 0.02])
    assert np.allclose(tick_world[[0, 2]], pad_tick([0, 0, 0.3], 1.0)[1])      # the same CCW convention
