"""PURE of Django: candidate 3D models of an object from its masks and camera poses.

Seed 002 §III-D/E reconstructs each object densely (PMVS) at 16 parameter settings, meshes
every result (Poisson) and lets people pick the best model (§III-F). The simulated robot
has no photo-consistency to exploit on flat-coloured primitives, so its dense step is a
**visual hull** on a voxel grid -- a voxel is kept when it projects inside the object's
silhouette in enough of the views that see it -- at 16 settings of three parameters:

* ``voxel`` (the grid resolution, m);
* ``erosion`` (pixels the silhouettes are eroded by before carving: people outline a little
  outside the object, so some erosion removes the halo; too much eats the object);
* ``agreement`` (share of the views that see a voxel that must have it inside the
  silhouette: 1.0 is the classic hull, less tolerates a view whose mask is short of the
  object -- an occluded view, a sloppy outline -- at the price of a fatter model).

:func:`visual_hull` carves, :func:`surface_nets` meshes the occupancy (a naive surface nets
extraction of the 0.5 level of the smoothed occupancy: one vertex per boundary cell at the
mean of its edge crossings, one quad per crossing grid edge -- watertight like marching
cubes' output, without its case table), :func:`mesh_volume` checks it, and
:func:`occupancy_iou` scores a candidate against the true shape (what the simulated
graders perceive). :func:`visual_hull_reference` is the straightforward per-voxel Python
loop the benchmark compares with.

Cameras follow MuJoCo's convention: a camera at ``position`` with rotation ``rotation``
(columns: the camera's x right, y up and z backwards axes in world coordinates) and a
vertical field of view ``fovy`` (degrees) images the point ``p`` at
``u = w/2 + f x/(-z)``, ``v = h/2 - f y/(-z)`` where ``(x, y, z) = R^T (p - c)`` and
``f = (h/2) / tan(fovy/2)``; pixel ``(row, col) = (floor(v), floor(u))``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: MuJoCo's convention (see the module notes)."""

    position: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]  # 3 x 3, columns are the camera axes
    fovy: float
    width: int
    height: int

    @property
    def focal(self) -> float:
        return (self.height / 2.0) / math.tan(math.radians(self.fovy) / 2.0)

    def project(self, points: FloatArray) -> tuple[FloatArray, FloatArray, BoolArray]:
        """``(u, v, in_front)`` of world ``points`` of shape ``(n, 3)``: continuous image
        coordinates (column, row) and whether each point is in front of the camera."""
        rot = np.asarray(self.rotation, dtype=np.float64)
        local = (np.asarray(points, dtype=np.float64) - np.asarray(self.position)) @ rot
        depth = -local[:, 2]
        front = depth > 1e-6
        safe = np.where(front, depth, 1.0)
        u = self.width / 2.0 + self.focal * local[:, 0] / safe
        v = self.height / 2.0 - self.focal * local[:, 1] / safe
        return u, v, front


def look_at(position: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> FloatArray:
    """The 3 x 3 rotation (columns x right, y up, z backwards) of a camera at
    ``position`` looking at ``target``."""
    eye, aim = np.asarray(position, np.float64), np.asarray(target, np.float64)
    back = eye - aim
    back /= np.linalg.norm(back)
    right = np.cross(np.asarray(up, np.float64), back)
    if np.linalg.norm(right) < 1e-9:  # looking straight down: any right will do
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    upward = np.cross(back, right)
    return np.stack([right, upward, back], axis=1)


@dataclass(frozen=True)
class Grid:
    """An axis-aligned voxel grid: ``shape`` voxels of side ``voxel`` from ``origin`` (the
    corner of voxel (0, 0, 0)); voxel centres at ``origin + (index + 0.5) * voxel``."""

    origin: tuple[float, float, float]
    voxel: float
    shape: tuple[int, int, int]

    @classmethod
    def around(cls, low: ArrayLike, high: ArrayLike, voxel: float) -> Grid:
        lo = np.asarray(low, np.float64)
        counts = np.maximum(1, np.ceil((np.asarray(high, np.float64) - lo) / voxel)).astype(int)
        return cls(tuple(float(x) for x in lo), float(voxel), tuple(int(n) for n in counts))  # type: ignore[arg-type]

    def centres(self) -> FloatArray:
        """Voxel centres, shape ``(nx * ny * nz, 3)`` in C order of the index."""
        axes = [self.origin[a] + (np.arange(self.shape[a]) + 0.5) * self.voxel for a in range(3)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    @property
    def high(self) -> FloatArray:
        return np.asarray(self.origin) + np.asarray(self.shape) * self.voxel


@dataclass(frozen=True)
class HullSetting:
    """One reconstruction parameter setting (see the module notes)."""

    voxel: float
    erosion: int
    agreement: float

    @property
    def key(self) -> str:
        return f"v{self.voxel * 1000:.1f}mm-e{self.erosion}-a{self.agreement:.2f}"


def hull_settings(quick: bool = False) -> list[HullSetting]:
    """The 16 settings: 2 resolutions x 4 erosions x 2 agreements."""
    voxels = (0.008, 0.005) if quick else (0.005, 0.003)
    return [HullSetting(v, e, a) for v, e, a in itertools.product(voxels, (0, 1, 2, 4), (1.0, 0.8))]


def erode(mask: BoolArray, pixels: int) -> BoolArray:
    """``mask`` eroded by a disc of radius ``pixels`` (0: unchanged)."""
    if pixels <= 0:
        return np.asarray(mask, dtype=bool)
    size = 2 * pixels + 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    out = cv2.erode(np.asarray(mask, np.uint8), disc, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return out.astype(bool)


def dilate(mask: BoolArray, pixels: int) -> BoolArray:
    if pixels <= 0:
        return np.asarray(mask, dtype=bool)
    size = 2 * pixels + 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return cv2.dilate(np.asarray(mask, np.uint8), disc).astype(bool)


def silhouette_votes(
    points: FloatArray, masks: Sequence[BoolArray], cameras: Sequence[Camera]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For every point: in how many views it lies inside the silhouette, and how many views
    see it at all (in front of the camera and inside the frame). Shapes ``(n,)``."""
    inside = np.zeros(len(points), dtype=np.int64)
    seen = np.zeros(len(points), dtype=np.int64)
    for mask, camera in zip(masks, cameras, strict=True):
        u, v, front = camera.project(points)
        col, row = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        ok = front & (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
        seen += ok
        hit = np.zeros(len(points), dtype=bool)
        hit[ok] = mask[row[ok], col[ok]]
        inside += hit
    return inside, seen


def visual_hull(
    masks: Sequence[BoolArray],
    cameras: Sequence[Camera],
    grid: Grid,
    *,
    erosion: int = 0,
    agreement: float = 1.0,
    floor: float | None = 0.0,
) -> BoolArray:
    """Occupancy of ``grid`` (shape ``grid.shape``) carved from the silhouettes.

    A voxel centre is kept when it lies inside the eroded silhouette in at least
    ``ceil(agreement * seen - 1e-9)`` of the ``seen`` views that see it (and ``seen >= 2``).
    Voxel centres below ``floor`` (the table top) are empty. More ``erosion`` or a higher
    ``agreement`` never adds a voxel.
    """
    if not 0.0 < agreement <= 1.0:
        raise ValueError("agreement must be in (0, 1]")
    if len(masks) != len(cameras):
        raise ValueError("one mask per camera")
    points = grid.centres()
    eroded = [erode(m, erosion) for m in masks]
    inside, seen = silhouette_votes(points, eroded, cameras)
    need = np.ceil(agreement * seen - 1e-9)
    keep = (seen >= 2) & (inside >= need) & (inside > 0)
    if floor is not None:
        keep &= points[:, 2] >= floor
    result: BoolArray = keep.reshape(grid.shape)
    return result


def visual_hull_reference(
    masks: Sequence[BoolArray],
    cameras: Sequence[Camera],
    grid: Grid,
    *,
    erosion: int = 0,
    agreement: float = 1.0,
    floor: float | None = 0.0,
) -> BoolArray:
    """:func:`visual_hull` written voxel by voxel in plain Python (the benchmark's peer)."""
    eroded = [erode(m, erosion) for m in masks]
    rots = [np.asarray(c.rotation, np.float64) for c in cameras]
    out = np.zeros(grid.shape, dtype=bool)
    nx, ny, nz = grid.shape
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                x = grid.origin[0] + (i + 0.5) * grid.voxel
                y = grid.origin[1] + (j + 0.5) * grid.voxel
                z = grid.origin[2] + (k + 0.5) * grid.voxel
                if floor is not None and z < floor:
                    continue
                inside = seen = 0
                for mask, cam, rot in zip(eroded, cameras, rots, strict=True):
                    dx, dy, dz = x - cam.position[0], y - cam.position[1], z - cam.position[2]
                    lx = dx * rot[0, 0] + dy * rot[1, 0] + dz * rot[2, 0]
                    ly = dx * rot[0, 1] + dy * rot[1, 1] + dz * rot[2, 1]
                    lz = dx * rot[0, 2] + dy * rot[1, 2] + dz * rot[2, 2]
                    if -lz <= 1e-6:
                        continue
                    col = math.floor(cam.width / 2.0 + cam.focal * lx / -lz)
                    row = math.floor(cam.height / 2.0 - cam.focal * ly / -lz)
                    if 0 <= col < cam.width and 0 <= row < cam.height:
                        seen += 1
                        inside += bool(mask[row, col])
                if seen >= 2 and inside > 0 and inside >= math.ceil(agreement * seen - 1e-9):
                    out[i, j, k] = True
    return out


def largest_component(occupancy: BoolArray) -> BoolArray:
    """The largest 26-connected part of ``occupancy`` (all False stays all False)."""
    labels, count = ndimage.label(occupancy, structure=np.ones((3, 3, 3)))
    if count <= 1:
        return np.asarray(occupancy, dtype=bool)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    result: BoolArray = labels == int(np.argmax(sizes))
    return result


def object_bounds(
    masks: Sequence[BoolArray],
    cameras: Sequence[Camera],
    workspace: tuple[ArrayLike, ArrayLike],
    *,
    voxel: float = 0.01,
    pad: float = 0.02,
) -> tuple[FloatArray, FloatArray] | None:
    """Where the object is: a coarse hull over the ``workspace`` box ``(low, high)`` with
    dilated silhouettes, its largest part's box grown by ``pad``. None when empty."""
    grid = Grid.around(workspace[0], workspace[1], voxel)
    occupancy = visual_hull([dilate(m, 2) for m in masks], cameras, grid, agreement=0.8)
    occupancy = largest_component(occupancy)
    if not occupancy.any():
        return None
    index = np.argwhere(occupancy)
    low = np.asarray(grid.origin) + index.min(axis=0) * voxel - pad
    high = np.asarray(grid.origin) + (index.max(axis=0) + 1) * voxel + pad
    low[2] = max(low[2], float(np.asarray(workspace[0], np.float64)[2]))
    return low, high


# --------------------------------------------------------------------------- meshing


@dataclass
class Mesh:
    """A triangle mesh: ``vertices`` (n, 3) in metres, ``faces`` (m, 3) vertex indices,
    counter-clockwise seen from outside."""

    vertices: FloatArray
    faces: NDArray[np.int64]

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


_CORNERS = np.array(list(itertools.product((0, 1), repeat=3)), dtype=np.int64)
_EDGES = [
    (a, b)
    for a in range(8)
    for b in range(a + 1, 8)
    if int(np.abs(_CORNERS[a] - _CORNERS[b]).sum()) == 1
]


def surface_nets(field: FloatArray, level: float, grid: Grid) -> Mesh:
    """The ``level`` surface of ``field`` (sampled at ``grid``'s voxel centres, inside where
    ``field > level``) by naive surface nets. ``field`` is padded with an outside layer so
    the mesh is closed."""
    f = np.pad(np.asarray(field, np.float64) - level, 1, constant_values=-1.0)
    nx, ny, nz = f.shape
    cells = (nx - 1, ny - 1, nz - 1)
    corner_values = np.stack(
        [f[dx : dx + cells[0], dy : dy + cells[1], dz : dz + cells[2]] for dx, dy, dz in _CORNERS]
    )
    positive = corner_values > 0
    active = positive.any(axis=0) & ~positive.all(axis=0)
    index = -np.ones(cells, dtype=np.int64)
    active_idx = np.argwhere(active)
    index[active] = np.arange(len(active_idx))
    total = np.zeros((len(active_idx), 3))
    count = np.zeros(len(active_idx))
    cv = corner_values[:, active]  # (8, n_active)
    for a, b in _EDGES:
        fa, fb = cv[a], cv[b]
        cross = (fa > 0) != (fb > 0)
        t = np.where(cross, fa / np.where(cross, fa - fb, 1.0), 0.0)
        point = _CORNERS[a][None, :] + t[:, None] * (_CORNERS[b] - _CORNERS[a])[None, :]
        total += np.where(cross[:, None], point, 0.0)
        count += cross
    local = total / np.maximum(count, 1)[:, None]
    # padded cell (i, j, k) spans field samples i..i+1; sample s sits at origin + (s - 1 + 0.5) v
    vertices = np.asarray(grid.origin) + (active_idx + local - 0.5) * grid.voxel
    faces: list[NDArray[np.int64]] = []
    inside = f > 0
    for axis in range(3):
        a1, a2 = [d for d in range(3) if d != axis]
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, -1), slice(1, None)
        flips = inside[tuple(lo)] != inside[tuple(hi)]
        points = np.argwhere(flips)
        keep = (
            (points[:, a1] >= 1)
            & (points[:, a2] >= 1)
            & (points[:, a1] <= cells[a1] - 1)
            & (points[:, a2] <= cells[a2] - 1)
        )
        points = points[keep]
        if not len(points):
            continue
        quads = []
        for d1, d2 in ((0, 0), (1, 0), (1, 1), (0, 1)):
            c = points.copy()
            c[:, a1] -= 1 - d1
            c[:, a2] -= 1 - d2
            quads.append(index[c[:, 0], c[:, 1], c[:, 2]])
        quad = np.stack(quads, axis=1)
        outward = inside[points[:, 0], points[:, 1], points[:, 2]]  # inside at the low end
        # (a1, a2, axis) is right-handed for axis 0 and 2, left-handed for axis 1
        ccw = outward if axis != 1 else ~outward
        quad[~ccw] = quad[~ccw][:, ::-1]
        faces.append(np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]]))
    face_array = np.concatenate(faces) if faces else np.zeros((0, 3), dtype=np.int64)
    return Mesh(vertices=vertices, faces=face_array.astype(np.int64))


def mesh_occupancy(occupancy: BoolArray, grid: Grid, *, smooth: bool = True) -> Mesh:
    """The surface of a voxel occupancy (smoothed by a 3-voxel box filter first)."""
    field = occupancy.astype(np.float64)
    if smooth:
        field = ndimage.uniform_filter(field, size=3, mode="constant")
    return surface_nets(field, 0.5, grid)


def mesh_volume(mesh: Mesh) -> float:
    """Signed volume (divergence theorem): positive for outward-facing triangles."""
    if mesh.empty:
        return 0.0
    tri = mesh.vertices[mesh.faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


# --------------------------------------------------------------------------- scoring


Inside = Callable[[FloatArray], BoolArray]


def occupancy_lookup(occupancy: BoolArray, grid: Grid, points: FloatArray) -> BoolArray:
    """Whether each point falls into an occupied voxel of ``grid``."""
    index = np.floor((points - np.asarray(grid.origin)) / grid.voxel).astype(np.int64)
    ok = np.all((index >= 0) & (index < np.asarray(grid.shape)), axis=1)
    out = np.zeros(len(points), dtype=bool)
    out[ok] = occupancy[index[ok, 0], index[ok, 1], index[ok, 2]]
    return out


def occupancy_iou(
    occupancy: BoolArray,
    grid: Grid,
    inside: Inside,
    bounds: tuple[ArrayLike, ArrayLike],
    *,
    step: float = 0.002,
) -> float:
    """IoU of a candidate's occupancy with the true shape (``inside(points)``), both
    sampled on a ``step`` grid over ``bounds`` (which should cover both)."""
    probe = Grid.around(bounds[0], bounds[1], step)
    points = probe.centres()
    truth = inside(points)
    model = occupancy_lookup(occupancy, grid, points)
    union = int(np.count_nonzero(truth | model))
    return float(np.count_nonzero(truth & model)) / union if union else 0.0
