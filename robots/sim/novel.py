"""PURE of Django: seed 002's novel-object robot in MuJoCo -- capture, models, turntables.

A table carries several objects the robot has never seen (primitives and a compound of
distinct shapes standing for the paper's grocery items: boxes, a can, a bottle, a ball).
The robot drives to **4 base positions** around the table and at each one moves its arm
camera through several **views** (seed 002 §III-A). The camera takes a short burst per view
while the arm settles: a frame taken while the camera still turns is smeared along the
motion (the blur length is the angular speed x exposure x focal length; the smear is
:func:`robots.sim.vision.motion_blur` of the sharp render along the projected motion).
:class:`robots.sim.vision.BlurFilter` keeps the frames at a local maximum of gradient
energy per burst. Camera poses are known (the arm's kinematics; the paper recovers them by
bundle adjustment).

What the simulation knows and the robot does not: the true visible mask of every object in
every frame (MuJoCo's segmentation render) and each object's true shape
(:meth:`NovelObject.inside`). The simulated people use the first (outlines around the true
masks, :mod:`robots.sim.crowd_geometry`); the second scores candidate models.

:func:`candidate_models` builds the 16 candidates of one object (visual hulls of
:mod:`robots.sim.hull`); :class:`Turntable` renders each as a short orbit (frames and an
animated PNG for a grade HIT). The grasp is in :mod:`robots.sim.novel_grasp`.
"""

from __future__ import annotations

import io
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Sequence  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike, NDArray  # noqa: E402
from PIL import Image as PILImage  # noqa: E402

from robots.sim.hull import (  # noqa: E402
    BoolArray,
    Camera,
    FloatArray,
    Grid,
    HullSetting,
    Mesh,
    hull_settings,
    largest_component,
    look_at,
    mesh_occupancy,
    object_bounds,
    occupancy_iou,
    visual_hull,
)
from robots.sim.vision import BlurFilter, motion_blur  # noqa: E402

Image = NDArray[np.uint8]

#: The neutral background of masked crops (seed 002 §III-C: "masked object images").
NEUTRAL = (236, 238, 242)

TABLE_HALF = (0.35, 0.35)
WORKSPACE = ((-0.25, -0.25, 0.0), (0.25, 0.25, 0.22))


# --------------------------------------------------------------------------- objects


@dataclass(frozen=True)
class Part:
    """One primitive of an object, in the object's frame: MuJoCo ``type`` (box, cylinder,
    capsule, sphere, ellipsoid), MuJoCo ``size`` and position."""

    type: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def inside(self, local: FloatArray) -> BoolArray:
        """Which points (object frame, shape (n, 3)) are inside this part."""
        p = local - np.asarray(self.pos)
        s = self.size
        if self.type == "box":
            result: BoolArray = np.all(np.abs(p) <= np.asarray(s[:3]), axis=1)
        elif self.type == "cylinder":
            result = (np.hypot(p[:, 0], p[:, 1]) <= s[0]) & (np.abs(p[:, 2]) <= s[1])
        elif self.type == "capsule":
            z = np.clip(p[:, 2], -s[1], s[1])
            result = np.linalg.norm(p - np.stack([0 * z, 0 * z, z], axis=1), axis=1) <= s[0]
        elif self.type == "sphere":
            result = np.linalg.norm(p, axis=1) <= s[0]
        elif self.type == "ellipsoid":
            result = np.sum((p / np.asarray(s[:3])) ** 2, axis=1) <= 1.0
        else:
            raise ValueError(f"unknown part type {self.type!r}")
        return result

    def half_height(self) -> float:
        """Half the part's vertical extent."""
        if self.type == "box" or self.type == "ellipsoid":
            return self.size[2]
        if self.type == "cylinder":
            return self.size[1]
        if self.type == "capsule":
            return self.size[1] + self.size[0]
        return self.size[0]  # sphere

    def bottom(self) -> float:
        """Lowest z of the part in the object frame."""
        return self.pos[2] - self.half_height()


@dataclass(frozen=True)
class NovelObject:
    """An object unknown to the robot: ``parts`` (object frame, origin on the table under
    the object), colour, mass (kg) and friction."""

    name: str
    parts: tuple[Part, ...]
    rgba: tuple[float, float, float, float]
    mass: float = 0.15
    friction: float = 1.0

    def inside_local(self, local: FloatArray) -> BoolArray:
        out = np.zeros(len(local), dtype=bool)
        for part in self.parts:
            out |= part.inside(local)
        return out

    def height(self) -> float:
        """The object's height (top of its highest part)."""
        return max(p.pos[2] + p.half_height() for p in self.parts)


def _standing(parts: Sequence[Part]) -> tuple[Part, ...]:
    """``parts`` moved up so the lowest one rests on z = 0."""
    low = min(p.bottom() for p in parts)
    return tuple(Part(p.type, p.size, (p.pos[0], p.pos[1], p.pos[2] - low)) for p in parts)


#: The object library, in the order the scenes take them (the quick run uses the first 3).
LIBRARY: tuple[NovelObject, ...] = (
    NovelObject("milk box", _standing([Part("box", (0.032, 0.022, 0.05))]), (0.85, 0.35, 0.2, 1)),
    NovelObject("can", _standing([Part("cylinder", (0.028, 0.05))]), (0.25, 0.6, 0.3, 1), 0.2),
    NovelObject("ball", _standing([Part("sphere", (0.032,))]), (0.9, 0.75, 0.15, 1), 0.08, 0.9),
    NovelObject(
        "bottle",
        _standing(
            [Part("cylinder", (0.024, 0.04)), Part("cylinder", (0.012, 0.02), (0, 0, 0.058))]
        ),
        (0.3, 0.45, 0.85, 1),
        0.18,
    ),
    NovelObject("drink box", _standing([Part("box", (0.025, 0.018, 0.038))]), (0.7, 0.3, 0.75, 1)),
    NovelObject(
        "medicine bottle", _standing([Part("capsule", (0.02, 0.022))]), (0.95, 0.95, 0.9, 1), 0.06
    ),
)


@dataclass
class Placement:
    """An object on the table: position of its origin (x, y) and yaw (rad)."""

    obj: NovelObject
    x: float
    y: float
    yaw: float

    def to_local(self, points: FloatArray) -> FloatArray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = np.asarray(points, np.float64) - np.array([self.x, self.y, 0.0])
        return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)

    def inside(self, points: FloatArray) -> BoolArray:
        """Whether world points lie inside the object as placed."""
        return self.obj.inside_local(self.to_local(points))

    def bounds(self, pad: float = 0.02) -> tuple[FloatArray, FloatArray]:
        r = max(
            math.hypot(abs(p.pos[0]), abs(p.pos[1]))
            + (math.hypot(p.size[0], p.size[1]) if p.type in ("box", "ellipsoid") else p.size[0])
            for p in self.obj.parts
        )
        top = self.obj.height()
        low = np.array([self.x - r - pad, self.y - r - pad, 0.0])
        high = np.array([self.x + r + pad, self.y + r + pad, top + pad])
        return low, high


def place_objects(
    objects: Sequence[NovelObject], rng: np.random.Generator, *, spread: float = 0.16
) -> list[Placement]:
    """Random non-overlapping placements (centres at least 11 cm apart) near the centre."""
    placed: list[Placement] = []
    for obj in objects:
        for _attempt in range(500):
            x, y = rng.uniform(-spread, spread, 2)
            if all(math.hypot(x - p.x, y - p.y) >= 0.11 for p in placed):
                break
        placed.append(Placement(obj, float(x), float(y), float(rng.uniform(0, math.pi))))
    return placed


def _geom_xml(part: Part, rgba: Sequence[float], name: str, extra: str = "") -> str:
    size = " ".join(f"{v:.5f}" for v in part.size)
    pos = " ".join(f"{v:.5f}" for v in part.pos)
    colour = " ".join(f"{v:.3f}" for v in rgba)
    return (
        f'<geom name="{name}" type="{part.type}" size="{size}" pos="{pos}" rgba="{colour}" '
        f'material="object" {extra}/>'
    )


def _quat_z(yaw: float) -> str:
    return f"{math.cos(yaw / 2):.6f} 0 0 {math.sin(yaw / 2):.6f}"


ASSETS = """
<asset>
  <texture name="table" type="2d" builtin="checker" rgb1=".62 .58 .52" rgb2=".5 .46 .42"
           width="256" height="256" mark="random" random="0.02" markrgb=".3 .3 .3"/>
  <material name="table" texture="table" texrepeat="10 10"/>
  <texture name="grain" type="2d" builtin="flat" rgb1="1 1 1" width="64" height="64"
           mark="random" random="0.12" markrgb=".55 .55 .55"/>
  <material name="object" texture="grain" texrepeat="2 2" specular="0.2"/>
  <texture name="sky" type="skybox" builtin="gradient" rgb1=".75 .8 .85" rgb2=".35 .38 .42"
           width="64" height="64"/>
</asset>
"""


def scene_xml(placements: Sequence[Placement]) -> str:
    """The capture scene: a textured table (top at z = 0), the objects (static), lights and
    a camera on a mocap body (the arm's wrist)."""
    bodies = []
    for i, placement in enumerate(placements):
        geoms = "".join(
            _geom_xml(part, placement.obj.rgba, f"obj{i}_p{j}")
            for j, part in enumerate(placement.obj.parts)
        )
        bodies.append(
            f'<body name="obj{i}" pos="{placement.x:.5f} {placement.y:.5f} 0" '
            f'quat="{_quat_z(placement.yaw)}">{geoms}</body>'
        )
    tx, ty = TABLE_HALF
    return f"""
<mujoco model="novel-objects">
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/>
    <headlight ambient=".35 .35 .35" diffuse=".45 .45 .45"/></visual>
  {ASSETS}
  <worldbody>
    <light pos="0.4 -0.3 1.2" dir="-0.3 0.25 -1" diffuse=".5 .5 .5" castshadow="true"/>
    <geom name="table" type="box" size="{tx} {ty} 0.02" pos="0 0 -0.02" material="table"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" rgba=".3 .32 .35 1"/>
    {"".join(bodies)}
    <body name="wrist" mocap="true" pos="0 -0.7 0.5"><camera name="eye" fovy="50"/></body>
  </worldbody>
</mujoco>"""


# --------------------------------------------------------------------------- capture


@dataclass
class Frame:
    """One captured frame: the image, the camera (its pose at mid-exposure), the base
    position and view it belongs to, the blur it has (pixels of smear; 0 = sharp) and the
    true visible mask of each object (index into the scene's placements)."""

    index: int
    image: Image
    camera: Camera
    base: int
    view: int
    blur: float
    truth: dict[int, BoolArray] = field(repr=False, default_factory=dict)
    kept: bool = False
    energy: float = 0.0


@dataclass
class CaptureConfig:
    """Image acquisition (seed 002 §III-A): ``bases`` positions around the table, ``views``
    arm views per base, ``burst`` frames per view of which ``sharp_per_burst`` are taken
    with the camera settled, the others while it still turns."""

    bases: int = 4
    views: int = 3
    burst: int = 3
    width: int = 320
    height: int = 240
    distance: float = 0.52
    elevations: tuple[float, ...] = (32.0, 48.0, 62.0)
    exposure: float = 0.02  # s
    max_speed: float = 1.6  # rad/s of the still-moving camera
    min_speed: float = 0.5

    @classmethod
    def quick(cls) -> CaptureConfig:
        return cls(views=2, width=160, height=120, elevations=(36.0, 58.0))


class NovelScene:
    """The capture scene of ``placements`` with an offscreen renderer."""

    def __init__(self, placements: Sequence[Placement], width: int, height: int) -> None:
        self.placements = list(placements)
        self.model = mujoco.MjModel.from_xml_string(scene_xml(self.placements))
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.renders = 0
        body_of_geom = self.model.geom_bodyid
        self.object_of_geom = {
            g: int(mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, body_of_geom[g])[3:])
            for g in range(self.model.ngeom)
            if (
                mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, body_of_geom[g]) or ""
            ).startswith("obj")
        }
        self.fovy = float(self.model.cam_fovy[0])

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> NovelScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def camera_at(self, position: ArrayLike, target: ArrayLike) -> Camera:
        rotation = look_at(position, target)
        x, y, z = (float(v) for v in np.asarray(position, np.float64))
        rows = tuple((float(r[0]), float(r[1]), float(r[2])) for r in rotation)
        return Camera(
            (x, y, z),
            rows,
            self.fovy,
            self.width,
            self.height,
        )

    def _pose(self, camera: Camera) -> None:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.asarray(camera.rotation, np.float64).ravel())
        self.data.mocap_pos[0] = camera.position
        self.data.mocap_quat[0] = quat
        mujoco.mj_forward(self.model, self.data)

    def render(self, camera: Camera) -> Image:
        self._pose(camera)
        self.renderer.update_scene(self.data, camera="eye")
        self.renders += 1
        return np.asarray(self.renderer.render(), dtype=np.uint8).copy()

    def masks(self, camera: Camera) -> dict[int, BoolArray]:
        """True visible mask of each object in the view (segmentation render)."""
        self._pose(camera)
        self.renderer.enable_segmentation_rendering()
        try:
            self.renderer.update_scene(self.data, camera="eye")
            seg = self.renderer.render()
        finally:
            self.renderer.disable_segmentation_rendering()
        self.renders += 1
        ids, types = seg[..., 0], seg[..., 1]
        geom = types == int(mujoco.mjtObj.mjOBJ_GEOM)
        out: dict[int, BoolArray] = {}
        for g, obj in self.object_of_geom.items():
            hit = geom & (ids == g)
            if hit.any():
                out[obj] = out.get(obj, np.zeros_like(hit)) | hit
        return out


def capture(scene: NovelScene, config: CaptureConfig, rng: np.random.Generator) -> list[Frame]:
    """Every frame of the acquisition run, in capture order (base, view, burst)."""
    frames: list[Frame] = []
    for base in range(config.bases):
        azimuth = 2 * math.pi * base / config.bases + math.pi / 4
        for view in range(config.views):
            elevation = math.radians(config.elevations[view % len(config.elevations)])
            az = azimuth + rng.uniform(-0.25, 0.25)
            distance = config.distance * rng.uniform(0.92, 1.08)
            target = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.03])
            position = target + distance * np.array(
                [
                    math.cos(elevation) * math.cos(az),
                    math.cos(elevation) * math.sin(az),
                    math.sin(elevation),
                ]
            )
            camera = scene.camera_at(position, target)
            sharp = scene.render(camera)
            truth = scene.masks(camera)
            settled = set(rng.choice(config.burst, size=1, replace=False).tolist())
            for k in range(config.burst):
                blur = 0.0
                image = sharp
                if k not in settled:
                    speed = rng.uniform(config.min_speed, config.max_speed)
                    blur = float(max(2, round(speed * config.exposure * camera.focal)))
                    angle = float(rng.uniform(0, 180))
                    image = motion_blur(sharp, int(blur), angle)
                frames.append(Frame(len(frames), image, camera, base, view, float(blur), truth))
    return frames


def blur_filter(frames: Sequence[Frame], *, burst: int) -> list[Frame]:
    """Mark and return the frames :class:`BlurFilter` keeps (one window per burst)."""
    groups = [f.base * 1000 + f.view for f in frames]
    chooser = BlurFilter(window=2 * burst - 1, tolerance=0.6, floor_ratio=0.25)
    chooser.fit([f.image for f in frames], groups)
    for frame, keep, energy in zip(frames, chooser.keep_, chooser.energies_, strict=True):
        frame.kept, frame.energy = bool(keep), float(energy)
    return [f for f in frames if f.kept]


def masked_crop(image: Image, mask: BoolArray, *, size: int = 96, pad: int = 4) -> Image:
    """The object cut out on the neutral background, its box grown by ``pad`` and scaled
    into a ``size`` x ``size`` square (seed 002's masked object images)."""
    rows, cols = np.nonzero(mask)
    if not len(rows):
        return np.full((size, size, 3), NEUTRAL, np.uint8)
    r0, r1 = max(0, rows.min() - pad), min(mask.shape[0], rows.max() + 1 + pad)
    c0, c1 = max(0, cols.min() - pad), min(mask.shape[1], cols.max() + 1 + pad)
    cut = np.where(mask[..., None], image, np.array(NEUTRAL, np.uint8))[r0:r1, c0:c1]
    side = max(r1 - r0, c1 - c0)
    square = np.full((side, side, 3), NEUTRAL, np.uint8)
    top, left = (side - (r1 - r0)) // 2, (side - (c1 - c0)) // 2
    square[top : top + r1 - r0, left : left + c1 - c0] = cut
    scaled = PILImage.fromarray(square).resize((size, size), PILImage.Resampling.BILINEAR)
    return np.asarray(scaled, dtype=np.uint8)


# --------------------------------------------------------------------------- candidates


@dataclass
class Candidate:
    """One candidate model of an object: its setting, occupancy on its grid, mesh and
    (simulation only) its IoU with the true shape."""

    key: str
    setting: HullSetting
    grid: Grid
    occupancy: BoolArray
    mesh: Mesh
    quality: float = 0.0

    @property
    def points(self) -> FloatArray:
        """Surface points of the model (the mesh vertices), world frame of the capture."""
        return self.mesh.vertices


def candidate_models(
    masks: Sequence[BoolArray],
    cameras: Sequence[Camera],
    *,
    settings: Sequence[HullSetting] | None = None,
    quick: bool = False,
    truth: Placement | None = None,
) -> list[Candidate]:
    """The candidates of one object from its masks (one per view) and the cameras.

    The object is located by a coarse hull over the workspace (:func:`object_bounds`); each
    setting then carves its own grid over that box, keeps the largest part and meshes it.
    With ``truth`` each candidate's ``quality`` is its IoU with the true shape.
    """
    settings = list(settings or hull_settings(quick))
    bounds = object_bounds(masks, cameras, WORKSPACE)
    out: list[Candidate] = []
    if bounds is None:
        return out
    low, high = bounds
    for setting in settings:
        grid = Grid.around(low, high, setting.voxel)
        occupancy = visual_hull(
            masks, cameras, grid, erosion=setting.erosion, agreement=setting.agreement
        )
        occupancy = largest_component(occupancy)
        mesh = mesh_occupancy(occupancy, grid)
        candidate = Candidate(setting.key, setting, grid, occupancy, mesh)
        if truth is not None:
            tl, th = truth.bounds(0.03)
            probe_low = np.minimum(low, tl)
            probe_high = np.maximum(high, th)
            candidate.quality = occupancy_iou(
                occupancy,
                grid,
                truth.inside,
                (probe_low, probe_high),
                step=0.003 if quick else 0.002,
            )
        out.append(candidate)
    return out


# --------------------------------------------------------------------------- turntable


def _mesh_xml(name: str, mesh: Mesh) -> str:
    vertices = " ".join(f"{v:.5f}" for v in mesh.vertices.ravel())
    faces = " ".join(str(int(i)) for i in mesh.faces.ravel())
    return f'<mesh name="{name}" vertex="{vertices}" face="{faces}" inertia="shell"/>'


class Turntable:
    """Renders candidate meshes on a grey stage, orbiting the camera (a "video" per model).

    All candidates of one object are compiled into one MuJoCo model, each at its own
    spot on the stage (2 m apart), so the orbit of any of them is a camera move."""

    def __init__(self, meshes: Sequence[Mesh], rgba: Sequence[float], *, size: int = 96) -> None:
        self.centres: list[FloatArray] = []
        self.radii: list[float] = []
        assets, geoms = [], []
        for i, mesh in enumerate(meshes):
            spot = np.array([2.0 * i, 0.0, 0.0])
            if mesh.empty:
                self.centres.append(spot + [0, 0, 0.03])
                self.radii.append(0.05)
                continue
            low, high = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
            middle = (low + high) / 2.0
            shifted = Mesh(mesh.vertices - [middle[0], middle[1], low[2]] + spot, mesh.faces)
            assets.append(_mesh_xml(f"m{i}", shifted))
            colour = " ".join(f"{v:.3f}" for v in rgba)
            geoms.append(
                f'<geom type="mesh" mesh="m{i}" rgba="{colour}" contype="0" conaffinity="0"/>'
            )
            self.centres.append(spot + [0, 0, (high[2] - low[2]) / 2.0])
            self.radii.append(float(np.linalg.norm(high - low) / 2.0))
        xml = f"""
<mujoco model="turntable">
  <!-- the candidates stand 2 m apart: a fixed extent keeps the near plane at 1 cm -->
  <statistic extent="1" center="0 0 0"/>
  <visual><headlight ambient=".4 .4 .4" diffuse=".5 .5 .5"/><map znear="0.01" zfar="60"/></visual>
  <asset>{"".join(assets)}</asset>
  <worldbody>
    <light pos="0 -1 2" dir="0 0.5 -1" diffuse=".6 .6 .6" castshadow="false"/>
    <geom type="plane" size="40 40 .1" pos="0 0 0" rgba=".82 .83 .85 1" contype="0" conaffinity="0"/>
    {"".join(geoms)}
    <body name="rig" mocap="true" pos="0 -1 0.5"><camera name="eye" fovy="40"/></body>
  </worldbody>
</mujoco>"""
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, size, size)
        self.renders = 0

    def close(self) -> None:
        self.renderer.close()

    def frames(self, index: int, n: int = 6, *, elevation: float = 30.0) -> list[Image]:
        """``n`` frames of candidate ``index`` seen from all around."""
        centre, radius = self.centres[index], self.radii[index]
        distance = max(0.12, radius / math.tan(math.radians(20.0)) * 1.15)
        out = []
        for k in range(n):
            az = 2 * math.pi * k / n
            el = math.radians(elevation)
            eye = centre + distance * np.array(
                [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
            )
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, look_at(eye, centre).ravel())
            self.data.mocap_pos[0], self.data.mocap_quat[0] = eye, quat
            mujoco.mj_forward(self.model, self.data)
            self.renderer.update_scene(self.data, camera="eye")
            out.append(np.asarray(self.renderer.render(), dtype=np.uint8).copy())
            self.renders += 1
        return out


def animated_png(frames: Sequence[Image], *, ms: int = 250) -> bytes:
    """An animated PNG (APNG) looping over ``frames``."""
    images = [PILImage.fromarray(np.asarray(f, np.uint8)) for f in frames]
    out = io.BytesIO()
    images[0].save(out, format="PNG", save_all=True, append_images=images[1:], duration=ms, loop=0)
    return out.getvalue()


def frame_strip(frames: Sequence[Image]) -> Image:
    """The frames side by side (a still of a turntable)."""
    return np.concatenate(list(frames), axis=1)


def pixels_key(image: Image) -> str:
    """A key for what an image shows (its decoded pixels): how the simulated people
    recognise a picture the platform sends them."""
    import hashlib

    array = np.ascontiguousarray(np.asarray(image, np.uint8)[..., :3])
    return hashlib.sha256(array.tobytes() + str(array.shape).encode()).hexdigest()[:32]
