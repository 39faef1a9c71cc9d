"""PURE of Django: grasp an object with the model the crowd picked, lift it, drop it in a bin.

Seed 002 §III-H, §IV: the object stands alone on the table; the robot recognises it (the
paper's MOPED gives a 6-DoF pose; here the true pose plus a few millimetres and degrees of
noise -- the simulated robot does not run feature matching) and plans a grasp on the
**model**, not on the object: the model's surface points are put at the recognised pose
and a parallel-jaw grasp is chosen among closing directions every 10 degrees (finger tips just
above the table, the palm above the model's top), preferring narrow widths the jaws can open around with
a clearance and flat, parallel contact patches (a force-closure proxy: share of the band's
points near both jaw planes). The physics (MuJoCo) then decides what happens to the real
object:

* a model fatter than the object only opens the jaws wider; a model thinner than it or
  off-centre brings a finger down on the object or pushes it along the table while the
  jaws close; a model that is too short brings the palm down on the object's top;
* the wrist follows its kinematic target through a stiff weld, the fingers are force
  driven, and everything touches everything.

Outcome per run (the paper's two metrics): **completed** when the object ends in the bin;
**flawless** when, in addition, the gripper never touched the table or the bin, the
object did not slide on the table while the jaws closed (< 5 mm), did not slip or turn
in the hand (it rose with the wrist, tilt < 20 degrees) and did not touch the table once
lifted. :func:`grasp_run` returns a :class:`GraspOutcome` with the reasons.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Sequence  # noqa: E402
from dataclasses import asdict, dataclass, field  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from robots.sim.hull import FloatArray  # noqa: E402
from robots.sim.novel import ASSETS, NovelObject, Placement, _geom_xml, _quat_z  # noqa: E402

_DT = 0.002
FINGER_HALF = (0.012, 0.006, 0.05)  # x (along the jaw), y (thickness), z
FINGER_REST = 0.07  # finger centre from the wrist axis when fully open
MAX_GAP = 2 * (FINGER_REST - FINGER_HALF[1])  # 0.128 m between the jaws
CLEARANCE = 0.015  # each side, beyond the model's width
SQUEEZE = 12.0  # N per finger
BIN_CENTRE = (0.32, 0.0)
BIN_HALF = 0.1
BIN_WALL = 0.07
SAFE_Z = 0.22
_PARTS = ("bin", "gripper", "object", "table", "other")  # sorted: pairs come out in this order


@dataclass(frozen=True)
class Grasp:
    """A planned grasp in the grasp scene's world: jaw centre (x, y), finger-centre height
    z, closing direction ``yaw`` (rad, the direction the fingers move along), the jaw
    opening and the planner's score."""

    x: float
    y: float
    z: float
    yaw: float
    opening: float
    width: float
    score: float


def model_to_scene(points: FloatArray, captured: Placement, seen: Placement) -> FloatArray:
    """Model points in the capture scene's frame, moved to where the object is seen now
    (the recognised pose ``seen``): through the object's frame of ``captured``."""
    local = captured.to_local(points)
    c, s = math.cos(seen.yaw), math.sin(seen.yaw)
    world = np.stack(
        [
            c * local[:, 0] - s * local[:, 1] + seen.x,
            s * local[:, 0] + c * local[:, 1] + seen.y,
            local[:, 2],
        ],
        axis=1,
    )
    return world


def plan_grasp(points: FloatArray) -> Grasp | None:
    """The best parallel-jaw grasp on model ``points`` (world frame), or None when the
    model is empty or wider than the jaws in every direction."""
    if len(points) < 4:
        return None
    top = float(points[:, 2].max())
    # finger tips just above the table, the palm above the model's top
    z = max(FINGER_HALF[2] + 0.004, top - FINGER_HALF[2] + 0.012)
    near = points[points[:, 2] >= z - FINGER_HALF[2]]
    if len(near) < 4:
        return None
    best: Grasp | None = None
    for deg in range(0, 180, 10):
        yaw = math.radians(deg)
        d = np.array([math.cos(yaw), math.sin(yaw)])
        e = np.array([-d[1], d[0]])
        along = near[:, :2] @ d
        across = near[:, :2] @ e
        lo, hi = float(along.min()), float(along.max())
        width = hi - lo
        opening = width + 2 * CLEARANCE
        if opening > MAX_GAP:
            continue
        flat = min(float(np.mean(along <= lo + 0.003)), float(np.mean(along >= hi - 0.003)))
        score = flat - 4.0 * width
        centre = d * (lo + hi) / 2 + e * (float(across.min()) + float(across.max())) / 2
        if best is None or score > best.score:
            best = Grasp(float(centre[0]), float(centre[1]), z, yaw, opening, width, score)
    return best


@dataclass
class GraspOutcome:
    """One run: completed (object in the bin), flawless, and why not (``reasons``: fixed
    phrases; ``slide`` in metres and ``tilt`` in degrees carry the amounts)."""

    object: str
    completed: bool
    flawless: bool
    reasons: list[str] = field(default_factory=list)
    planned: bool = True
    slide: float = 0.0
    tilt: float = 0.0
    width_error: float = 0.0
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def grasp_scene_xml(placement: Placement) -> str:
    """The grasp scene: table, bin, the object on a free joint, a parallel gripper on a
    welded mocap wrist (two force-driven fingers)."""
    obj = placement.obj
    geoms = "".join(
        _geom_xml(
            part,
            obj.rgba,
            f"target_p{j}",
            f'mass="{obj.mass / len(obj.parts):.4f}" friction="{obj.friction} 0.02 0.002" condim="4"',
        )
        for j, part in enumerate(obj.parts)
    )
    bx, by = BIN_CENTRE
    t = 0.006
    wall = 'type="box" rgba=".35 .45 .55 1" material="table"'
    walls = "".join(
        f'<geom name="bin_{n}" {wall} size="{sx} {sy} {BIN_WALL / 2}" pos="{px} {py} {BIN_WALL / 2}"/>'
        for n, sx, sy, px, py in (
            ("n", BIN_HALF + t, t, bx, by + BIN_HALF + t),
            ("s", BIN_HALF + t, t, bx, by - BIN_HALF - t),
            ("e", t, BIN_HALF, bx + BIN_HALF + t, by),
            ("w", t, BIN_HALF, bx - BIN_HALF - t, by),
        )
    )
    fx, fy, fz = FINGER_HALF
    finger = (
        f'type="box" size="{fx} {fy} {fz}" rgba=".15 .15 .17 1" friction="1.5 0.02 0.002" '
        'condim="4" mass="0.05"'
    )
    return f"""
<mujoco model="novel-grasp">
  <option timestep="{_DT}" cone="elliptic" impratio="10"/>
  <visual><global offwidth="640" offheight="480"/>
    <headlight ambient=".35 .35 .35" diffuse=".5 .5 .5"/></visual>
  {ASSETS}
  <worldbody>
    <light pos="0.3 -0.4 1.2" dir="-0.2 0.3 -1" diffuse=".5 .5 .5"/>
    <geom name="table" type="box" size="0.6 0.45 0.02" pos="0.1 0 -0.02" material="table"/>
    <geom name="bin_floor" type="box" size="{BIN_HALF} {BIN_HALF} 0.003" pos="{bx} {by} 0.003"
          rgba=".35 .45 .55 1"/>
    {walls}
    <body name="target" pos="{placement.x:.5f} {placement.y:.5f} 0.0005"
          quat="{_quat_z(placement.yaw)}"><freejoint/>{geoms}</body>
    <body name="wrist_target" mocap="true" pos="0 0 {SAFE_Z}"/>
    <body name="wrist" pos="0 0 {SAFE_Z}">
      <freejoint/>
      <geom name="palm" type="box" size="0.02 {FINGER_REST + 0.01} 0.01" pos="0 0 {fz + 0.012}"
            rgba=".25 .25 .28 1" mass="0.4"/>
      <body name="finger_l" pos="0 {-FINGER_REST} 0">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 {FINGER_REST}" damping="6"/>
        <geom name="finger_l" {finger}/>
      </body>
      <body name="finger_r" pos="0 {FINGER_REST} 0">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 {FINGER_REST}" damping="6"/>
        <geom name="finger_r" {finger}/>
      </body>
    </body>
    <camera name="side" pos="0.15 -0.75 0.45" xyaxes="1 0 0 0 0.5 0.87" fovy="50"/>
  </worldbody>
  <equality><weld body1="wrist_target" body2="wrist" solref="0.004 1"/></equality>
  <actuator>
    <motor name="close_l" joint="finger_l" ctrlrange="-60 60"/>
    <motor name="close_r" joint="finger_r" ctrlrange="-60 60"/>
  </actuator>
</mujoco>"""


def _yaw_quat(yaw: float) -> FloatArray:
    # the fingers move along the wrist's y axis: turn the wrist so that y points along yaw
    angle = yaw - math.pi / 2
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


class GraspScene:
    """One object on the table, the gripper and the bin; :meth:`run` executes a grasp."""

    def __init__(self, placement: Placement, *, render: tuple[int, int] | None = None) -> None:
        self.placement = placement
        self.model = mujoco.MjModel.from_xml_string(grasp_scene_xml(placement))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.body = m.body("target").id
        self.mocap = int(m.body_mocapid[m.body("wrist_target").id])
        self.fingers = [m.joint("finger_l").id, m.joint("finger_r").id]
        self.finger_q = [int(m.jnt_qposadr[j]) for j in self.fingers]
        self.finger_v = [int(m.jnt_dofadr[j]) for j in self.fingers]
        self.act = [m.actuator("close_l").id, m.actuator("close_r").id]
        names = {
            g: (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "") for g in range(m.ngeom)
        }
        self.table = {g for g, n in names.items() if n == "table"}
        self.bin = {g for g, n in names.items() if n.startswith("bin")}
        self.gripper = {g for g, n in names.items() if n in ("palm", "finger_l", "finger_r")}
        self.object = {g for g, n in names.items() if n.startswith("target")}
        self.part_code = np.full(m.ngeom, _PARTS.index("other"), dtype=np.int64)
        for code, geoms in enumerate((self.bin, self.gripper, self.object, self.table)):
            self.part_code[list(geoms)] = code
        self.steps = 0
        self.renderer: mujoco.Renderer | None = None
        if render is not None:
            self.renderer = mujoco.Renderer(m, render[1], render[0])
        mujoco.mj_forward(m, self.data)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()

    def render(self) -> np.ndarray:
        assert self.renderer is not None
        self.renderer.update_scene(self.data, camera="side")
        return np.asarray(self.renderer.render(), dtype=np.uint8).copy()

    # -- state ------------------------------------------------------------------------

    def object_pos(self) -> FloatArray:
        return np.asarray(self.data.xpos[self.body], np.float64).copy()

    def object_tilt(self) -> float:
        """Angle (degrees) between the object's z axis and the vertical."""
        zaxis = np.asarray(self.data.xmat[self.body]).reshape(3, 3)[:, 2]
        return float(math.degrees(math.acos(float(np.clip(zaxis[2], -1.0, 1.0)))))

    def contacts(self) -> set[tuple[str, str]]:
        """Which pairs of parts touch now, e.g. ``("gripper", "table")`` (names sorted)."""
        n = self.data.ncon
        if n == 0:
            return set()
        geoms = np.asarray(self.data.contact.geom[:n])
        codes = np.sort(self.part_code[geoms], axis=1)
        return {(_PARTS[a], _PARTS[b]) for a, b in {tuple(row) for row in codes.tolist()}}

    # -- motion ------------------------------------------------------------------------

    def _fingers(self, mode: str, gap: float) -> None:
        for a, q, v in zip(self.act, self.finger_q, self.finger_v, strict=True):
            if mode == "squeeze":
                self.data.ctrl[a] = SQUEEZE
            else:  # hold the opening: each finger at FINGER_REST - gap/2 - thickness from the axis
                target = max(0.0, FINGER_REST - FINGER_HALF[1] - gap / 2)
                self.data.ctrl[a] = float(
                    np.clip(
                        800.0 * (target - self.data.qpos[q]) - 40.0 * self.data.qvel[v], -60, 60
                    )
                )

    def _move(
        self,
        goal: Sequence[float],
        quat: FloatArray,
        *,
        speed: float,
        fingers: tuple[str, float],
        watch: list[set[tuple[str, str]]],
        settle: float = 0.15,
    ) -> None:
        start = np.asarray(self.data.mocap_pos[self.mocap], np.float64).copy()
        goal_arr = np.asarray(goal, np.float64)
        seconds = float(np.linalg.norm(goal_arr - start)) / speed
        steps = max(1, int(seconds / _DT))
        self.data.mocap_quat[self.mocap] = quat
        for k in range(steps + int(settle / _DT)):
            s = min(1.0, (k + 1) / steps)
            s = s * s * (3 - 2 * s)
            self.data.mocap_pos[self.mocap] = start + s * (goal_arr - start)
            self._fingers(*fingers)
            mujoco.mj_step(self.model, self.data)
            self.steps += 1
            if k % 5 == 0:
                watch.append(self.contacts())

    def settle(self, seconds: float) -> None:
        for _ in range(int(seconds / _DT)):
            mujoco.mj_step(self.model, self.data)
            self.steps += 1

    def run(self, grasp: Grasp | None, frames: list[np.ndarray] | None = None) -> GraspOutcome:
        """Execute ``grasp`` (None: no model to plan with) and judge the run."""
        name = self.placement.obj.name
        self.settle(0.3)
        if grasp is None:
            return GraspOutcome(name, False, False, ["no grasp on the model"], planned=False)
        quat = _yaw_quat(grasp.yaw)
        # start high over the object, already turned and open
        self.data.mocap_pos[self.mocap] = [grasp.x, grasp.y, SAFE_Z]
        self.data.mocap_quat[self.mocap] = quat
        wrist = int(self.model.jnt_qposadr[self.model.body_jntadr[self.model.body("wrist").id]])
        self.data.qpos[wrist : wrist + 3] = [grasp.x, grasp.y, SAFE_Z]
        self.data.qpos[wrist + 3 : wrist + 7] = quat
        mujoco.mj_forward(self.model, self.data)
        opening = ("open", grasp.opening)
        watch: list[set[tuple[str, str]]] = []
        self._move(
            [grasp.x, grasp.y, SAFE_Z], quat, speed=0.3, fingers=opening, watch=watch, settle=0.3
        )
        if frames is not None and self.renderer is not None:
            frames.append(self.render())
        before = self.object_pos()
        self._move([grasp.x, grasp.y, grasp.z], quat, speed=0.25, fingers=opening, watch=watch)
        if frames is not None and self.renderer is not None:
            frames.append(self.render())
        descend = list(watch)
        watch.clear()
        for k in range(int(0.5 / _DT)):
            self._fingers("squeeze", 0.0)
            mujoco.mj_step(self.model, self.data)
            self.steps += 1
            if k % 5 == 0:
                watch.append(self.contacts())
        closing = list(watch)
        watch.clear()
        slide = float(np.linalg.norm((self.object_pos() - before)[:2]))
        grip_z = self.object_pos()[2]
        lift = 0.12
        squeeze = ("squeeze", 0.0)
        self._move(
            [grasp.x, grasp.y, grasp.z + lift], quat, speed=0.2, fingers=squeeze, watch=watch
        )
        if frames is not None and self.renderer is not None:
            frames.append(self.render())
        rose = float(self.object_pos()[2] - grip_z)
        tilt = self.object_tilt()
        lifted = list(watch)
        watch.clear()
        bx, by = BIN_CENTRE
        self._move([bx, by, SAFE_Z], quat, speed=0.3, fingers=squeeze, watch=watch)
        self._move([bx, by, BIN_WALL + 0.1], quat, speed=0.2, fingers=squeeze, watch=watch)
        carried = list(watch)
        watch.clear()
        self._move(
            [bx, by, BIN_WALL + 0.1],
            quat,
            speed=0.2,
            fingers=("open", MAX_GAP),
            watch=watch,
            settle=0.6,
        )
        self._move(
            [bx, by, SAFE_Z], quat, speed=0.3, fingers=("open", MAX_GAP), watch=watch, settle=0.2
        )
        released = list(watch)
        self.settle(0.5)
        if frames is not None and self.renderer is not None:
            frames.append(self.render())
        end = self.object_pos()
        inside = (
            abs(end[0] - bx) < BIN_HALF and abs(end[1] - by) < BIN_HALF and end[2] < BIN_WALL + 0.02
        )
        reasons = []
        every = descend + closing + lifted + carried + released
        if any(("gripper", "table") in c for c in every):
            reasons.append("gripper touched the table")
        if any(("bin", "gripper") in c for c in every):
            reasons.append("gripper touched the bin")
        if any(("gripper", "object") in c for c in descend):
            reasons.append("a finger hit the object on the way down")
        if slide > 0.005:
            reasons.append("object slid on the table while the jaws closed")
        if rose < 0.8 * lift:
            reasons.append("object slipped in the hand")
        if tilt > 20.0:
            reasons.append("object turned in the hand")
        if any(("object", "table") in c for c in lifted[len(lifted) // 3 :] + carried):
            reasons.append("object touched the table once lifted")
        if not inside:
            reasons.append("object not in the bin")
        return GraspOutcome(
            name,
            completed=bool(inside),
            flawless=bool(inside) and not reasons,
            reasons=reasons,
            slide=slide,
            tilt=tilt,
            seconds=self.steps * _DT,
        )


def recognised(
    placement: Placement, rng: np.random.Generator, *, mm: float = 3.0, deg: float = 2.0
) -> Placement:
    """The pose the robot's recognition reports: the true one plus Gaussian noise."""
    return Placement(
        placement.obj,
        placement.x + float(rng.normal(0, mm / 1000)),
        placement.y + float(rng.normal(0, mm / 1000)),
        placement.yaw + math.radians(float(rng.normal(0, deg))),
    )


def grasp_run(
    obj: NovelObject,
    model_points: FloatArray | None,
    captured: Placement,
    rng: np.random.Generator,
    *,
    frames: list[np.ndarray] | None = None,
    render: tuple[int, int] | None = None,
) -> GraspOutcome:
    """One trial: ``obj`` put alone on the table at a random pose, recognised, a grasp
    planned on the model (``model_points`` in the capture frame of ``captured``; None for
    an unusable model), executed in physics and judged."""
    here = Placement(
        obj,
        float(rng.uniform(-0.12, 0.0)),
        float(rng.uniform(-0.08, 0.08)),
        float(rng.uniform(0, math.pi)),
    )
    grasp = None
    if model_points is not None and len(model_points):
        points = model_to_scene(model_points, captured, recognised(here, rng))
        grasp = plan_grasp(points)
    scene = GraspScene(here, render=render)
    try:
        outcome = scene.run(grasp, frames)
    finally:
        scene.close()
    if grasp is not None:
        true_points = _true_band_width(here, grasp)
        outcome.width_error = grasp.width - true_points
    return outcome


def _true_band_width(placement: Placement, grasp: Grasp) -> float:
    """The object's true width along the closing direction at the contact height."""
    d = np.array([math.cos(grasp.yaw), math.sin(grasp.yaw)])
    e = np.array([-d[1], d[0]])
    s = np.linspace(-0.1, 0.1, 201)
    t = np.linspace(-0.1, 0.1, 201)
    ss, tt = np.meshgrid(s, t)
    xy = np.array([grasp.x, grasp.y]) + ss.ravel()[:, None] * d + tt.ravel()[:, None] * e
    inside = np.zeros(len(xy), dtype=bool)
    for z in np.linspace(0.002, placement.obj.height() - 0.002, 15):
        if z >= grasp.z - FINGER_HALF[2]:
            inside |= placement.inside(np.column_stack([xy, np.full(len(xy), z)]))
    if not inside.any():
        return 0.0
    along = ss.ravel()[inside]
    return float(along.max() - along.min())
