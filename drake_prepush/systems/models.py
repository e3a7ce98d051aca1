"""The object and the fixture, generated from a scenario and registered directly in a MultibodyPlant.

Frames: the object body frame is the scenario's frame O (x horizontal, z up, y out of plane, origin
where the scenario's vertices are measured), with the slab centred on y = 0. The task plane is the
world x-z plane (docs/mechanics.md); objects stay world-aligned (phi_O = 0) at every station.

Layout: each pusher gets its own *station*, a fixture slab at its own world y, so faces never get in
each other's way. At a station's *hover* pose the object is `gap_m` clear of the slab; the executor
approaches along the pusher normal, pushes, and retracts back to hover, then slides along world y to
the next station (a straight move that cannot hit another slab, since every slab is `gap_m` away
from the object's outline at hover). The paper's fixture was likewise a static body in mid-air ([P]
Sec. VI-B), not attached to anything.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import Box, Convex, InMemoryMesh
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from drake_prepush.scenario import Pusher, Scenario


@dataclass(frozen=True)
class Layout:
    """Where the stations are (metres, world frame)."""

    hover_x_m: float = 0.45          # object origin x at every hover pose
    hover_z_m: float = 0.30          # object origin z at every hover pose
    station_spacing_m: float = 0.12  # world y between stations
    gap_m: float = 0.006             # clearance between the object and a slab at hover
    slab_depth_m: float = 0.02       # slab size along the pusher normal
    slab_margin_m: float = 0.004     # slab overhang past each end of the support segment
    slab_thickness_ratio: float = 0.8  # slab y size / object thickness: the fingers straddle the slab

    def station_y(self, index: int, count: int) -> float:
        return (index - (count - 1) / 2.0) * self.station_spacing_m

    def hover_position(self, index: int, count: int) -> np.ndarray:
        """(3,) m: world position of the object frame O at station `index`'s hover pose."""
        return np.array([self.hover_x_m, self.station_y(index, count), self.hover_z_m])


def _polygon_moments(vertices: np.ndarray):
    """Area, centroid, and the second moments (int x^2, int z^2, int xz dA) about the origin."""
    x, z = vertices[:, 0], vertices[:, 1]
    xn, zn = np.roll(x, -1), np.roll(z, -1)
    cross = x * zn - xn * z
    area = cross.sum() / 2
    cx = ((x + xn) * cross).sum() / (6 * area)
    cz = ((z + zn) * cross).sum() / (6 * area)
    ixx = ((x * x + x * xn + xn * xn) * cross).sum() / 12
    izz = ((z * z + z * zn + zn * zn) * cross).sum() / 12
    ixz = ((x * zn + 2 * x * z + 2 * xn * zn + xn * z) * cross).sum() / 24
    return area, np.array([cx, cz]), ixx, izz, ixz


def object_spatial_inertia(scenario: Scenario) -> SpatialInertia:
    """Spatial inertia of the extruded polygon (uniform density) about O, with the scenario's mass and COM."""
    obj = scenario.object
    mass, thickness = obj.mass_kg, obj.thickness_m
    area, centroid, int_xx, int_zz, int_xz = _polygon_moments(np.asarray(obj.vertices, float))
    density = mass / area                       # kg per m^2 of polygon
    # Second moments about the centroid (parallel-axis theorem on the polygon integrals).
    sxx = density * (int_xx - area * centroid[0] ** 2)
    szz = density * (int_zz - area * centroid[1] ** 2)
    sxz = density * (int_xz - area * centroid[0] * centroid[1])
    through = mass * thickness ** 2 / 12        # the slab's extent along y
    inertia = RotationalInertia(szz + through, sxx + szz, sxx + through, 0.0, -sxz, 0.0)
    com = np.array([obj.center_of_mass[0], 0.0, obj.center_of_mass[1]])
    return SpatialInertia.MakeFromCentralInertia(mass, com, inertia)


def _is_axis_aligned_rectangle(piece: np.ndarray) -> bool:
    if len(piece) != 4:
        return False
    lo, hi = piece.min(axis=0), piece.max(axis=0)
    corners = {(a, b) for a in (lo[0], hi[0]) for b in (lo[1], hi[1])}
    return all(min(abs(px - a) + abs(pz - b) for a, b in corners) < 1e-12 for px, pz in piece)


def _prism_obj(piece: np.ndarray, thickness: float) -> str:
    """Wavefront OBJ text of a convex polygon (frame O, x-z) extruded along y by `thickness`."""
    half = thickness / 2
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for y in (-half, half) for x, z in piece]
    count = len(piece)
    for i in range(count):
        j = (i + 1) % count
        lines.append(f"f {i + 1} {j + 1} {count + j + 1} {count + i + 1}")
    lines.append("f " + " ".join(str(i + 1) for i in range(count)))
    lines.append("f " + " ".join(str(count + i + 1) for i in reversed(range(count))))
    return "\n".join(lines) + "\n"


def object_shapes(scenario: Scenario):
    """[(X_OG, shape)]: one Drake shape per convex piece of the object polygon.

    Axis-aligned rectangles become Boxes (exact and cheapest); other convex pieces become Convex
    prisms built in memory, so nothing is written to disk.
    """
    thickness = scenario.object.thickness_m
    shapes = []
    for index, piece in enumerate(scenario.object.pieces):
        piece = np.asarray(piece, float)
        if _is_axis_aligned_rectangle(piece):
            lo, hi = piece.min(axis=0), piece.max(axis=0)
            centre = (lo + hi) / 2
            size = hi - lo
            shapes.append((RigidTransform([centre[0], 0.0, centre[1]]), Box(size[0], thickness, size[1])))
        else:
            mesh = InMemoryMesh(mesh_file=MemoryFile(_prism_obj(piece, thickness), ".obj", f"piece{index}.obj"))
            shapes.append((RigidTransform(), Convex(mesh)))
    return shapes


def fixture_slab(scenario: Scenario, pusher: Pusher, layout: Layout):
    """(X_OF, Box): the slab of a pusher in the object frame at the hover pose.

    The slab's face lies on the pusher's support line (through its two contacts), moved `gap_m`
    outward (along -normal), and it spans the support segment plus `slab_margin_m` at each end.
    F has x along the pusher tangent, z along the inward normal (into the object), y out of plane.
    """
    normal = np.asarray(pusher.normal, float)
    tangent = np.array([-normal[1], normal[0]])
    contacts = np.asarray(pusher.contacts, float)
    middle = contacts.mean(axis=0)
    length = abs(float(tangent @ (contacts[1] - contacts[0]))) + 2 * layout.slab_margin_m
    centre = middle - normal * (layout.gap_m + layout.slab_depth_m / 2)
    # Columns of R_OF in 3-D (x, y, z): F_x = tangent, F_z = normal, F_y = F_z x F_x.
    fx = np.array([tangent[0], 0.0, tangent[1]])
    fz = np.array([normal[0], 0.0, normal[1]])
    fy = np.cross(fz, fx)
    rotation = RotationMatrix(np.column_stack([fx, fy, fz]))
    size = Box(length, scenario.object.thickness_m * layout.slab_thickness_ratio, layout.slab_depth_m)
    return RigidTransform(rotation, [centre[0], 0.0, centre[1]]), size
