"""A small triangle-mesh builder: closed solids with a class label, an instance
id and a colour per triangle.

Every primitive is a closed, outward-oriented solid (a box, a general
hexahedron, a vertical prism, a beam between two points), because a laser
only ever sees the outside of things: thin open sheets would let rays through
at grazing angles and leave hidden faces visible.
"""

from __future__ import annotations

import numpy as np

# faces of a hexahedron whose corners are bottom 0-3 (counter-clockwise seen
# from above) and top 4-7 (above 0-3); each quad listed counter-clockwise seen
# from outside, so the triangles' normals point out of the solid.
_HEX_QUADS = (
    (0, 3, 2, 1),  # bottom
    (4, 5, 6, 7),  # top
    (0, 1, 5, 4),  # side 0-1
    (1, 2, 6, 5),  # side 1-2
    (2, 3, 7, 6),  # side 2-3
    (3, 0, 4, 7),  # side 3-0
)
#: which face of :data:`_HEX_QUADS` is which, for per-face labels
FACE_NAMES = ("bottom", "top", "side01", "side12", "side23", "side30")


class MeshBuilder:
    """Collects solids; :meth:`arrays` returns the merged mesh."""

    def __init__(self):
        self._vertices: list[np.ndarray] = []
        self._triangles: list[np.ndarray] = []
        self._labels: list[np.ndarray] = []
        self._instances: list[np.ndarray] = []
        self._colors: list[np.ndarray] = []
        self._count = 0

    # ------------------------------------------------------------------ basics
    def add(self, vertices, triangles, label, instance=0, color=(180, 180, 180)) -> None:
        """Append a mesh; ``label`` is one code or one per triangle."""
        vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        t = len(triangles)
        self._vertices.append(vertices)
        self._triangles.append(triangles + self._count)
        self._labels.append(np.broadcast_to(np.asarray(label, dtype=np.uint8), (t,)).copy())
        self._instances.append(np.broadcast_to(np.asarray(instance, dtype=np.int32), (t,)).copy())
        self._colors.append(np.broadcast_to(np.asarray(color, dtype=np.uint8).reshape(-1, 3), (t, 3)).copy())
        self._count += len(vertices)

    def extend(self, other: MeshBuilder) -> None:
        v, t, lab, ins, col = other.arrays()
        if len(t):
            self.add(v, t, lab, ins, col)

    def arrays(self):
        """(vertices (m,3) float64, triangles (t,3) int64, label (t,) uint8, instance (t,) int32, color (t,3) uint8)."""
        if not self._triangles:
            return (np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.uint8),
                    np.zeros(0, np.int32), np.zeros((0, 3), np.uint8))
        return (
            np.concatenate(self._vertices),
            np.concatenate(self._triangles),
            np.concatenate(self._labels),
            np.concatenate(self._instances),
            np.concatenate(self._colors),
        )

    # ------------------------------------------------------------------ solids
    def hexahedron(self, corners, label, instance=0, color=(180, 180, 180), face_labels=None,
                   face_instances=None) -> None:
        """A closed hexahedron from 8 corners: bottom 0-3 counter-clockwise seen from
        above, top 4-7 above them. ``face_labels`` maps names in :data:`FACE_NAMES`
        to a label that replaces ``label`` on that face."""
        corners = np.asarray(corners, dtype=np.float64).reshape(8, 3)
        tris, labels, instances = [], [], []
        for name, (a, b, c, d) in zip(FACE_NAMES, _HEX_QUADS):
            lab = label if face_labels is None else face_labels.get(name, label)
            ins = instance if face_instances is None else face_instances.get(name, instance)
            tris += [(a, b, c), (a, c, d)]
            labels += [lab, lab]
            instances += [ins, ins]
        self.add(corners, tris, labels, instances, color)

    def box(self, lo, hi, label, instance=0, color=(180, 180, 180), face_labels=None, face_instances=None) -> None:
        """An axis-aligned box from corner ``lo`` to corner ``hi`` (x, y, z)."""
        (x0, y0, z0), (x1, y1, z1) = np.minimum(lo, hi), np.maximum(lo, hi)
        if x1 - x0 <= 1e-9 or y1 - y0 <= 1e-9 or z1 - z0 <= 1e-9:
            return
        corners = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
                   (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
        # side01 faces -y, side12 +x, side23 +y, side30 -x
        self.hexahedron(corners, label, instance, color, face_labels, face_instances)

    def prism(self, polygon, z0, z1, label, instance=0, color=(180, 180, 180)) -> None:
        """A vertical prism over a convex counter-clockwise plan polygon (k, 2)."""
        poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
        k = len(poly)
        bottom = np.column_stack([poly, np.full(k, z0)])
        top = np.column_stack([poly, np.full(k, z1)])
        verts = np.vstack([bottom, top])
        tris = []
        for i in range(1, k - 1):
            tris.append((0, i + 1, i))  # bottom, seen from below counter-clockwise
            tris.append((k, k + i, k + i + 1))
        for i in range(k):
            j = (i + 1) % k
            tris += [(i, j, k + j), (i, k + j, k + i)]
        self.add(verts, tris, label, instance, color)

    def cylinder(self, center, radius, z0, z1, label, instance=0, color=(180, 180, 180), sides=16) -> None:
        a = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
        poly = np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])
        self.prism(poly, z0, z1, label, instance, color)

    def beam(self, p0, p1, size, label, instance=0, color=(180, 180, 180)) -> None:
        """A square beam of side ``size`` from point ``p0`` to ``p1`` (any direction)."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        axis = p1 - p0
        length = np.linalg.norm(axis)
        if length < 1e-9:
            return
        axis /= length
        helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        u = np.cross(axis, helper)
        u /= np.linalg.norm(u)
        v = np.cross(axis, u)
        h = size / 2
        # a right-handed frame (u, v, axis): the hexahedron's "bottom" is the p0 end
        offs = [(-h, -h), (h, -h), (h, h), (-h, h)]
        corners = [p0 + a * u + b * v for a, b in offs] + [p1 + a * u + b * v for a, b in offs]
        self.hexahedron(corners, label, instance, color)
