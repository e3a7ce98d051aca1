"""Plots (matplotlib, Agg backend): motion cones with the object outline."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PUSHER_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
                  "tab:pink", "tab:olive"]


def pusher_colour(index: int) -> str:
    return PUSHER_COLOURS[index % len(PUSHER_COLOURS)]


def draw_object(ax, scenario, *, region: bool = True) -> None:
    """Object outline (and the pad region, dashed) on a 2-D axis, in mm."""
    outline = np.vstack([scenario.object.vertices, scenario.object.vertices[:1]]) * 1e3
    ax.plot(outline[:, 0], outline[:, 1], "k-", lw=1.5, label="object")
    if region:
        inset = scenario.pad_region.polygon
        inset = np.vstack([inset, inset[:1]]) * 1e3
        ax.plot(inset[:, 0], inset[:, 1], "k--", lw=0.8, label="pad region")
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
        contacts = pusher.contacts * 1e3
        ax.plot(contacts[:, 0], contacts[:, 1], "-", color=pusher_colour(index), lw=5, alpha=0.5,
                solid_capstyle="butt", label=f"{pusher.name} contact")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")


def plot_cones(scenario, pad_xz, report: dict, path: str) -> None:
    """Left: the object, pad and contacts. Right: each pusher's cone in scaled twist space."""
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
