"""Triangle meshes as plain numpy: built-in shapes with UVs, tangent frames, a UV fallback.

Nothing here touches the GPU. A :class:`MeshArrays` is what the shading pass draws: world-space
positions, unit normals, unit tangents with a handedness sign, UVs and triangle indices.

Conventions (every built-in follows them, and the tests check them):

* world space is right-handed with +y up; the front of a shape faces +z (glTF's convention);
* ``tangent.xyz`` is the unit direction of ∂P/∂u projected on the tangent plane, and the
  bitangent is ``B = w · (N × T)`` with ``w = tangent.w = ±1`` chosen so that ``B`` points along
  ∂P/∂v: the (T, B, N) frame is the one paper Eq. 9 perturbs;
* the built-in ``plane`` maps u to +x and v to -y, so its front view reads like the
  ``stylize texture`` image (row 0 at the top is v = 0); its UV frame is therefore left-handed
  (w = -1), which keeps the handedness path exercised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BUILTIN_SHAPES = ("plane", "sphere", "torus", "cube")
UV_SOURCES = ("mesh", "box")


@dataclass
class MeshArrays:
    """World-space triangles ready to draw; float32 attributes, uint32 indices."""

    positions: np.ndarray  # (V, 3)
    normals: np.ndarray  # (V, 3), unit
    tangents: np.ndarray  # (V, 4), unit xyz ⟂ normal, w = ±1
    uvs: np.ndarray  # (V, 2)
    indices: np.ndarray  # (T, 3)
    uv_source: str = "mesh"  # "mesh" (the file's or built-in UVs) or "box" (box projection)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) corners of the axis-aligned bounding box."""
        return self.positions.min(axis=0), self.positions.max(axis=0)

    def uv_bounds(self, uv_scale: float = 1.0) -> tuple[float, float, float, float]:
        """(U0, V0, U1, V1) of the scaled UVs; a degenerate axis is widened to a unit span."""
        uv = self.uvs.astype(np.float64) * uv_scale
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        for axis in range(2):
            if hi[axis] - lo[axis] <= 1e-9:
                lo[axis], hi[axis] = lo[axis] - 0.5, hi[axis] + 0.5
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def interleaved(self) -> np.ndarray:
        """(V, 12) float32 rows: position, normal, tangent, uv (mesh.vert's attribute order)."""
        return np.ascontiguousarray(np.hstack([
            self.positions, self.normals, self.tangents, self.uvs,
        ]).astype(np.float32))


def _grid_indices(rows: int, cols: int) -> np.ndarray:
    """Two counter-clockwise triangles per quad of a (rows+1) × (cols+1) vertex grid."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (r * (cols + 1) + c).ravel()
    b = a + 1
    d = a + cols + 1
    e = d + 1
    return np.stack([np.stack([a, d, b], 1), np.stack([b, d, e], 1)], 1).reshape(-1, 3)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(length, 1e-30)


def _outward(positions, normals, uvs, faces):
    """The same mesh with every triangle wound counter-clockwise seen from its normals' side."""
    corners = positions[faces]
    face_normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    flip = np.sum(face_normal * normals[faces].sum(axis=1), axis=1) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return positions, normals, uvs, faces


def builtin(name: str, detail: int = 64) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(positions, normals, uvs, faces) of a built-in shape, float64 / int64.

    One uv unit spans 2 world units on the plane and 2π on the sphere's equator and the
    torus's outer ring (cells stay round there); each cube face (side 2) takes a third of a
    unit. Seams duplicate vertices so every UV is continuous inside a triangle.
    """
    if name == "plane":
        # 2 × 2 in the z = 0 plane, facing +z; a 1-quad grid is exact (the map is affine).
        x, y = np.meshgrid([-1.0, 1.0], [1.0, -1.0])
        positions = np.stack([x.ravel(), y.ravel(), np.zeros(4)], 1)
        normals = np.tile([0.0, 0.0, 1.0], (4, 1))
        uvs = np.stack([(positions[:, 0] + 1) / 2, (1 - positions[:, 1]) / 2], 1)
        return _outward(positions, normals, uvs, _grid_indices(1, 1))
    if name == "sphere":
        rows, cols = detail, 2 * detail
        theta = np.linspace(0.0, math.pi, rows + 1)[:, None]  # from the north pole (+y)
        phi = np.linspace(0.0, 2 * math.pi, cols + 1)[None, :]
        # φ = 0 at the back (-z), so the u seam faces away from the front camera.
        normals = np.stack(np.broadcast_arrays(
            -np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)), -1)
        normals = normals.reshape(-1, 3)
        u = np.broadcast_to(phi / (2 * math.pi), (rows + 1, cols + 1)).ravel()
        v = np.broadcast_to(theta / (2 * math.pi), (rows + 1, cols + 1)).ravel()
        return _outward(normals.copy(), normals, np.stack([u, v], 1), _grid_indices(rows, cols))
    if name == "torus":
        major, minor = 1.0, 0.4
        rows, cols = detail // 2, 2 * detail
        tube = np.linspace(0.0, 2 * math.pi, rows + 1)[:, None]  # around the tube
        ring = np.linspace(0.0, 2 * math.pi, cols + 1)[None, :]  # around the y axis
        tube, ring = np.broadcast_arrays(tube, ring)
        # Ring angle 0 at the back (-z): the u seam faces away from the front camera.
        normals = np.stack([-np.cos(tube) * np.sin(ring), np.sin(tube),
                            -np.cos(tube) * np.cos(ring)], -1).reshape(-1, 3)
        centre = np.stack([-np.sin(ring), np.zeros_like(ring), -np.cos(ring)],
                          -1).reshape(-1, 3)
        positions = major * centre + minor * normals
        uvs = np.stack([ring.ravel() / (2 * math.pi),
                        minor / major * tube.ravel() / (2 * math.pi)], 1)
        return _outward(positions, normals, uvs, _grid_indices(rows, cols))
    if name == "cube":
        # Six faces of side 2; face k gets the atlas square (k % 3, k // 3) of side 1/3.
        faces = [  # (normal, direction of +u, direction of +v)
            ((0, 0, 1), (1, 0, 0), (0, -1, 0)), ((1, 0, 0), (0, 0, -1), (0, -1, 0)),
            ((0, 0, -1), (-1, 0, 0), (0, -1, 0)), ((-1, 0, 0), (0, 0, 1), (0, -1, 0)),
            ((0, 1, 0), (1, 0, 0), (0, 0, 1)), ((0, -1, 0), (1, 0, 0), (0, 0, -1)),
        ]
        positions, normals, uvs, indices = [], [], [], []
        for k, (n, right, down) in enumerate(faces):
            n, right, down = (np.array(a, float) for a in (n, right, down))
            base = len(positions)
            for s, t in ((0, 0), (1, 0), (0, 1), (1, 1)):
                positions.append(n + (2 * s - 1) * right + (2 * t - 1) * down)
                normals.append(n)
                uvs.append(((k % 3 + s) / 3, (k // 3 + t) / 3))
            indices += [[base, base + 1, base + 2], [base + 1, base + 3, base + 2]]
        return _outward(np.array(positions), np.array(normals), np.array(uvs),
                        np.array(indices))
    raise ValueError(f"unknown built-in shape {name!r}")


def cut_into_charts(positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray,
                    faces: np.ndarray, charts: tuple[int, int] = (4, 8), seed: int = 0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with a bad UV atlas, as an unwrapper that packs charts carelessly makes: the
    uv domain cut into ``charts`` = (rows, columns) charts by each triangle's centroid, each
    chart turned, scaled (0.4 to 2.5) and moved to a place of its own, the vertices on chart
    borders split. The surface is the same; its UVs jump at every chart edge (tests and the
    mapping samples show what triplanar and object mapping make of it)."""
    rng = np.random.default_rng(seed)
    rows, cols = charts
    lo, hi = uvs.min(0), uvs.max(0)
    # Cuts at random places (not at the shape's own symmetry lines, such as the sphere's 45°
    # meridians, where triplanar's blend zones lie too).
    where = (uvs[faces].mean(1) - lo) / np.maximum(hi - lo, 1e-12)
    chart = (np.searchsorted(np.sort(rng.uniform(0.0, 1.0, rows - 1)), where[:, 1]) * cols
             + np.searchsorted(np.sort(rng.uniform(0.0, 1.0, cols - 1)), where[:, 0]))
    angle = rng.uniform(0.0, 2 * math.pi, rows * cols)
    scale = np.exp(rng.uniform(math.log(0.4), math.log(2.5), rows * cols))
    offset = rng.uniform(0.0, 8.0, (rows * cols, 2))
    # One vertex per (vertex, chart) that uses it.
    keys, new_faces = np.unique(np.stack([faces.ravel(), np.repeat(chart, 3)], 1), axis=0,
                                return_inverse=True)
    vertex, which = keys[:, 0], keys[:, 1]
    c, s = np.cos(angle[which]), np.sin(angle[which])
    local = uvs[vertex] - lo
    turned = np.stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]], 1)
    new_uvs = turned * scale[which, None] + offset[which]
    return positions[vertex], normals[vertex], new_uvs, new_faces.reshape(-1, 3)


def triangle_uv_derivatives(
    positions: np.ndarray, uvs: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle (∂P/∂u, ∂P/∂v, |det|) of the affine map uv -> P (Lengyel 2001).

    ``det`` is the signed uv area (×2); triangles with |det| below 1e-12 of their squared uv
    extent have no usable parameterisation and are flagged by a zero in the third array.
    """
    p0, p1, p2 = (positions[faces[:, i]] for i in range(3))
    t0, t1, t2 = (uvs[faces[:, i]] for i in range(3))
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = t1 - t0, t2 - t0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    extent = np.maximum(np.abs(d1).max(1), np.abs(d2).max(1)) ** 2
    usable = np.abs(det) > 1e-12 * np.maximum(extent, 1e-30)
    inv = np.where(usable, 1.0 / np.where(usable, det, 1.0), 0.0)[:, None]
    dpdu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    dpdv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    return dpdu, dpdv, np.where(usable, np.abs(det), 0.0)


def vertex_tangents(
    positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, faces: np.ndarray
) -> np.ndarray:
    """(V, 4) unit tangents with handedness, from UVs (Lengyel's accumulation).

    Each triangle adds its ∂P/∂u and ∂P/∂v, weighted by its uv area (what the unnormalised
    cross products of Lengyel's method amount to), to its three vertices; the sums are made
    orthogonal to the vertex normal (Gram-Schmidt) and ``w`` is the sign of
    ``(N × T) · Σ ∂P/∂v``. A vertex no usable triangle touches (a degenerate pole) gets any
    unit vector perpendicular to its normal, with w = +1.
    """
    dpdu, dpdv, weight = triangle_uv_derivatives(positions, uvs, faces)
    tangent_sum = np.zeros_like(positions)
    bitangent_sum = np.zeros_like(positions)
    for corner in range(3):
        np.add.at(tangent_sum, faces[:, corner], dpdu * weight[:, None])
        np.add.at(bitangent_sum, faces[:, corner], dpdv * weight[:, None])
    n = _unit(normals)
    t = tangent_sum - n * np.sum(n * tangent_sum, axis=1, keepdims=True)
    degenerate = np.linalg.norm(t, axis=1) <= 1e-12 * np.maximum(
        np.linalg.norm(tangent_sum, axis=1), 1e-30)
    if np.any(degenerate):
        # Any perpendicular: cross with the world axis least aligned with the normal.
        nd = n[degenerate]
        axis = np.eye(3)[np.argmin(np.abs(nd), axis=1)]
        t[degenerate] = np.cross(nd, axis)
    t = _unit(t)
    w = np.where(np.sum(np.cross(n, t) * bitangent_sum, axis=1) < 0.0, -1.0, 1.0)
    return np.hstack([t, w[:, None]])


def box_projection(
    positions: np.ndarray, normals: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """UVs for a mesh that has none: each triangle projected along its dominant normal axis.

    The documented fallback for meshes without UVs ("box" or cube mapping): a triangle whose
    face normal is mostly along x takes uv = (z, y), along y (x, z), along z (x, y), divided
    by the largest bounding-box side so uv spans [0, 1]. Vertices are split per triangle, so
    each triangle keeps its own projection; seams appear where the dominant axis changes and
    opposite faces see mirrored patterns. Tangents come from these UVs like any others.
    Returns (positions, normals, uvs, faces) of the unwelded mesh.
    """
    corners = positions[faces]  # (T, 3, 3)
    face_normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    axis = np.argmax(np.abs(face_normal), axis=1)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    size = float(np.max(hi - lo)) or 1.0
    local = ((corners - lo) / size).reshape(-1, 3)
    u_axis = np.repeat(np.array([2, 0, 0])[axis], 3)
    v_axis = np.repeat(np.array([1, 2, 1])[axis], 3)
    rows = np.arange(local.shape[0])
    uvs = np.stack([local[rows, u_axis], local[rows, v_axis]], 1)
    new_faces = np.arange(3 * len(faces)).reshape(-1, 3)
    return corners.reshape(-1, 3), normals[faces].reshape(-1, 3), uvs, new_faces


def make_arrays(
    positions: np.ndarray,
    normals: np.ndarray | None,
    uvs: np.ndarray | None,
    faces: np.ndarray,
) -> MeshArrays:
    """Tangents (and, without UVs, box-projected UVs) for world-space triangles."""
    positions = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if normals is None:
        normals = _area_weighted_normals(positions, faces)
    normals = _unit(np.asarray(normals, dtype=np.float64))
    uv_source = "mesh"
    if uvs is None:
        positions, normals, uvs, faces = box_projection(positions, normals, faces)
        uv_source = "box"
    uvs = np.asarray(uvs, dtype=np.float64)
    tangents = vertex_tangents(positions, normals, uvs, faces)
    return MeshArrays(
        positions=positions.astype(np.float32),
        normals=normals.astype(np.float32),
        tangents=tangents.astype(np.float32),
        uvs=uvs.astype(np.float32),
        indices=faces.astype(np.uint32),
        uv_source=uv_source,
    )


def _area_weighted_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    corners = positions[faces]
    face_normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    out = np.zeros_like(positions)
    for corner in range(3):
        np.add.at(out, faces[:, corner], face_normal)
    return _unit(out)
