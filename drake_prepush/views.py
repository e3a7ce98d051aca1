"""Plots (matplotlib, Agg backend): motion cones and plans over the object outline.

matplotlib is imported by the plotting functions only; the helpers above them (pusher colours,
the real contact edges of a pusher) are plain numpy, shared with the Meshcat plan scene.
"""

from __future__ import annotations

import numpy as np

# matplotlib's tab10 (the plots' colours), as names for matplotlib and as RGB for Meshcat.
PUSHER_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
                  "tab:pink", "tab:olive"]
PUSHER_RGB = [(0.122, 0.467, 0.706), (1.0, 0.498, 0.055), (0.173, 0.627, 0.173), (0.839, 0.153, 0.157),
              (0.580, 0.404, 0.741), (0.549, 0.337, 0.294), (0.890, 0.467, 0.761), (0.737, 0.741, 0.133)]
SHORT_SEGMENT_M = 1e-3   # a segment whose pad path is shorter than this gets a marker: its line is invisible


def pusher_colour(index: int) -> str:
    return PUSHER_COLOURS[index % len(PUSHER_COLOURS)]


def pusher_rgb(index: int) -> tuple:
    return PUSHER_RGB[index % len(PUSHER_RGB)]


def contact_edges(vertices, pusher) -> list[np.ndarray]:
    """The parts of the object's boundary that touch the pusher's face: (2, 2) segments, m, frame O.

    The pusher's two contact points (geometry.support_segment) are the ends of the object's
    extreme boundary along -normal; on a U pushed from above they are the tops of both arms,
    and the line between them runs across the notch. This returns the object's edges that lie
    on that supporting line (or the single extreme vertex as a zero-length segment).
    """
    v = np.asarray(vertices, dtype=float)
    reach = v @ -np.asarray(pusher.normal, dtype=float)
    on_line = reach >= reach.max() - 1e-9
    edges = [np.array([v[i], v[(i + 1) % len(v)]]) for i in range(len(v)) if on_line[i] and on_line[(i + 1) % len(v)]]
    if not edges:
        edges = [np.array([v[on_line][0], v[on_line][0]])]
    return edges


def pad_tick(state, length: float) -> np.ndarray:
    """(2, 2): from the pad centre along the pad's orientation (the object's +z turned by theta, CCW)."""
    x, z, theta = (float(value) for value in state)
    return np.array([[x, z], [x - length * np.sin(theta), z + length * np.cos(theta)]])


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def draw_object(ax, scenario, *, region: bool = True) -> None:
    """Object outline (and the pad region, dashed) on a 2-D axis, in mm."""
    outline = np.vstack([scenario.object.vertices, scenario.object.vertices[:1]]) * 1e3
    ax.plot(outline[:, 0], outline[:, 1], "k-", lw=1.5, label="object")
    if region:
        for k, inset in enumerate(scenario.pad_region.parts):
            inset = np.vstack([inset, inset[:1]]) * 1e3
            ax.plot(inset[:, 0], inset[:, 1], "k--", lw=0.8, label=None if k else "pad region (pad centre)")
    com = scenario.object.center_of_mass * 1e3
    ax.plot(com[0], com[1], "kx", ms=7, label="centre of mass")
    from drake_prepush.mechanics import grasp_holding_half_width
    half_width = grasp_holding_half_width(scenario) * 1e3
    x0, z0, x1, z1 = scenario.object.vertices.min(0).tolist() + scenario.object.vertices.max(0).tolist()
    label = "grasp slips under gravity"
    for edge in (com[0] - half_width, com[0] + half_width):
        if x0 * 1e3 < edge < x1 * 1e3:
            ax.axvspan(*((edge, x1 * 1e3) if edge > com[0] else (x0 * 1e3, edge)), color="grey", alpha=0.15,
                       label=label)
            label = None
    for index, pusher in enumerate(scenario.pushers):
        label = f"{pusher.name} contact"
        for edge in contact_edges(scenario.object.vertices, pusher):
            edge = edge * 1e3
            ax.plot(edge[:, 0], edge[:, 1], "-", color=pusher_colour(index), lw=5, alpha=0.5,
                    solid_capstyle="butt", marker="o" if np.allclose(edge[0], edge[1]) else None, label=label)
            label = None
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")


def _draw_pads(ax, plan: dict, radius_mm: float) -> None:
    """The pad's footprint (a circle of the pad radius) and its orientation tick at every state."""
    from matplotlib.patches import Circle

    states = np.array(plan["states"], dtype=float)
    labelled = []                   # theta is written beside states at least 4 mm apart, so labels do not pile up
    for n, state in enumerate(states):
        ax.add_patch(Circle((state[0] * 1e3, state[1] * 1e3), radius_mm, fill=False, color="0.35", lw=0.8,
                            ls=":", label="pad footprint" if n == 0 else None))
        tick = pad_tick(state * [1e3, 1e3, 1.0], radius_mm)
        ax.plot(tick[:, 0], tick[:, 1], "-", color="0.2", lw=1.2,
                label="pad orientation (theta from +z, CCW)" if n == 0 else None)
        if all(np.hypot(*(state[:2] - other)) >= 4e-3 for other in labelled):
            labelled.append(state[:2])
            ax.annotate(f"θ {state[2]:+.2f}", (state[0] * 1e3, state[1] * 1e3), xytext=(4, -9),
                        textcoords="offset points", fontsize=6, color="0.2")


def plot_plan(plan: dict, scenario, path: str) -> None:
    """Draws plan_figure into a PNG (or any format matplotlib knows from the suffix)."""
    plt = _plt()
    fig = plan_figure(plan, scenario)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def plan_figure(plan: dict, scenario):
    """The object, its real pusher contacts and pad region; the pad-centre path coloured by pusher,
    the pad footprint and theta at each state, short segments marked; start and goal (mm).
    The legend sits outside the axes, right of them."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.6, 6))
    draw_object(ax, scenario)
    _draw_pads(ax, plan, scenario.grasp.pad_radius_m * 1e3)
    used, short_label = set(), "short segment (< 1 mm of pad travel)"
    for segment in plan["segments"]:
        a, b = np.array(segment["start_state"]) * 1e3, np.array(segment["end_state"]) * 1e3
        index, colour = segment["pusher"], pusher_colour(segment["pusher"])
        label = None if index in used else f"push: {scenario.pushers[index].name}"
        used.add(index)
        ax.annotate("", xy=(b[0], b[1]), xytext=(a[0], a[1]), arrowprops={"arrowstyle": "->", "color": colour, "lw": 2})
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color=colour, lw=2, label=label)
        if np.hypot(*(b[:2] - a[:2])) < SHORT_SEGMENT_M * 1e3:
            ax.plot((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, "D", color=colour, mec="black", ms=7, label=short_label)
            short_label = None
    start, goal = np.array(plan["start"]) * 1e3, np.array(plan["goal"]) * 1e3
    ax.plot(start[0], start[1], "o", color="black", ms=6, label="start")
    ax.plot(goal[0], goal[1], "*", color="gold", mec="black", ms=13, label="goal")
    verdict = "reached" if plan["reached"] else "not reached"
    ax.set_title(f"{scenario.name}: {plan['method']} plan, {len(plan['segments'])} segments, "
                 f"d = {plan['goal_distance']:.1e} (epsilon {plan['epsilon']:.0e}): {verdict}", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return fig


def plot_run(scenario, log: dict, path: str) -> None:
    """Draws run_figure into a PNG (or any format matplotlib knows from the suffix)."""
    plt = _plt()
    fig = run_figure(scenario, log)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _push_spans(rows: list, column: dict) -> list:
    """(segment index or "finish", pusher name, first time, last time) of each push phase of a run log
    ("push k (pusher)" and its corrections; the finish, "finish (pusher)" and its corrections)."""
    spans: dict = {}
    for row in rows:
        phase = row[column["phase"]]
        if phase.startswith(("push ", "finish (")):
            key = int(phase.split()[1]) if phase.startswith("push ") else "finish"
            pusher = phase[phase.index("(") + 1:phase.index(")")]
            _, first, _ = spans.get(key, (pusher, row[0], row[0]))
            spans[key] = (pusher, first, row[0])
    return [(key, *span) for key, span in spans.items()]


def run_figure(scenario, log: dict):
    """A simulated run (the log `prepush simulate` writes) against its plan. Left, in the object frame
    (mm): the planned pad-centre path of each segment, coloured by pusher, and the achieved one (black).
    Right, over simulated time: the relative angle theta achieved, with each segment's planned end state
    at the end of its push (the pushes shaded in their pusher's colour), and how far the object turned in
    the world (it should stay still on a face; a push that turns it by more than 0.05 rad is reported).
    The finish on another pusher, if one ran, is shaded hatched."""
    from drake_prepush.systems.report import LOG_COLUMNS, TURN_NOTICE_RAD

    plt = _plt()
    column = {name: k for k, name in enumerate(LOG_COLUMNS)}
    rows = log["log"]
    t = np.array([row[column["t_s"]] for row in rows], dtype=float)
    state = np.array([[row[column[name]] for name in ("x_m", "z_m", "theta_rad")] for row in rows], dtype=float)
    turn = np.unwrap(np.array([row[column["object_angle_rad"]] for row in rows], dtype=float))
    turn = turn - turn[0] if turn.size else turn
    names = [pusher.name for pusher in scenario.pushers]

    def colour_of(name: str) -> str:
        return pusher_colour(names.index(name) if name in names else 0)

    fig = plt.figure(figsize=(12, 6))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    path_ax, theta_ax, turn_ax = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    draw_object(path_ax, scenario)
    used = set()
    for report in log["segments"]:
        a, b = np.array(report["planned_start"]) * 1e3, np.array(report["planned_end"]) * 1e3
        path_ax.plot([a[0], b[0]], [a[1], b[1]], "-", color=colour_of(report["pusher"]), lw=2,
                     label=None if report["pusher"] in used else f"planned push: {report['pusher']}")
        used.add(report["pusher"])
    if state.size:
        path_ax.plot(state[:, 0] * 1e3, state[:, 1] * 1e3, "-", color="black", lw=1, label="achieved pad centre")
    start, goal = np.array(log["start"]) * 1e3, np.array(log["goal"]) * 1e3
    path_ax.plot(start[0], start[1], "o", color="black", ms=6, label="start")
    path_ax.plot(goal[0], goal[1], "*", color="gold", mec="black", ms=13, label="goal")
    if log.get("final_state"):
        final = np.array(log["final_state"]) * 1e3
        path_ax.plot(final[0], final[1], "s", color="white", mec="black", ms=6, label="final state")
    path_ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.13), ncol=2, borderaxespad=0.0)
    theta_ax.plot(t, state[:, 2] if state.size else t, "-", color="black", lw=1, label="theta achieved")
    turn_ax.plot(t, turn, "-", color="black", lw=1, label="object's turn in the world")
    for limit in (-TURN_NOTICE_RAD, TURN_NOTICE_RAD):
        turn_ax.axhline(limit, color="grey", ls="--", lw=0.8, label=None if limit < 0 else "reported beyond")
    reports = {report["index"]: report for report in log["segments"]}
    planned_label = "planned end state"
    for key, pusher, first, last in _push_spans(rows, column):
        colour = colour_of(pusher)
        for ax in (theta_ax, turn_ax):
            ax.axvspan(first, last, color=colour, alpha=0.15, hatch="//" if key == "finish" else None)
        if key in reports:
            theta_ax.plot(last, reports[key]["planned_end"][2], "o", color=colour, mec="black", ms=6,
                          label=planned_label)
            planned_label = None
    theta_ax.set_ylabel("theta [rad]")
    theta_ax.legend(fontsize=7, loc="best")
    turn_ax.set_ylabel("object turn [rad]")
    turn_ax.set_xlabel("simulated time [s]")
    turn_ax.legend(fontsize=7, loc="best")
    verdict = (f"failed: {log['failure']}" if log.get("failure") else
               f"d = {log['goal_distance']:.1e}, success at 6e-3: {'yes' if log['goal_distance'] <= 6e-3 else 'no'}")
    fig.suptitle(f"{log['scenario']}: {log['mode']} run, {len(log['segments'])} segments, {verdict}", fontsize=10)
    return fig


def plot_cones(scenario, pad_xz, report: dict, path: str) -> None:
    """Left: the object, pad and contacts. Right: each pusher's cone in scaled twist space."""
    plt = _plt()
    fig = plt.figure(figsize=(12, 5.5))
    ax2 = fig.add_subplot(1, 2, 1)
    draw_object(ax2, scenario)
    ax2.plot(pad_xz[0] * 1e3, pad_xz[1] * 1e3, "o", color="k", mfc="none", ms=10, label="pad")
    ax2.legend(fontsize=7, loc="upper right")
    ax2.set_title(f"{scenario.name}: pad at ({pad_xz[0] * 1e3:.1f}, {pad_xz[1] * 1e3:.1f}) mm")
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    re = scenario.grasp.torsion_radius_m
    for entry in report["pushers"]:
        if not entry["feasible"]:
            continue
        index = scenario.pusher_index(entry["name"])
        rays = np.array(entry["edge_twists"]) * np.array([1.0, 1.0, re])
        colour = pusher_colour(index)
        for k, ray in enumerate(rays):
            ax3.plot([0, ray[0]], [0, ray[1]], [0, ray[2]], color=colour, lw=2,
                     label=entry["name"] if k == 0 else None)
        # Faces between cyclically adjacent rays (ordered around their mean direction).
        axis = rays.sum(axis=0)
        e1 = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 * np.linalg.norm(axis) else [1.0, 0, 0])
        e2 = np.cross(axis, e1)
        order = np.argsort(np.arctan2(rays @ e2, rays @ e1))
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
        faces = [[np.zeros(3), rays[order[i]], rays[order[(i + 1) % 4]]] for i in range(4)]
        ax3.add_collection3d(Poly3DCollection(faces, color=colour, alpha=0.15))
    ax3.set_xlabel("v_x [m/s]")
    ax3.set_ylabel("v_z [m/s]")
    ax3.set_zlabel("r e omega [m/s]")
    ax3.set_title("motion cones (state rates, omega scaled by r e)")
    if ax3.get_legend_handles_labels()[0]:
        ax3.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
