"""PURE of Django: the stiffness-aware gripper of seed 001 §4.3 as a MuJoCo robot.

Kitchen-like objects of three stiffness classes (soft, medium, hard) stand on a table.
Each object is two halves joined by a compliant slide joint along the grip axis: a
spring of the class's stiffness keeps them apart, so squeezing the object with force
``F`` compresses it by about ``F / k``. A parallel gripper (two force-driven fingers on a
kinematic wrist) closes with the force of the stiffness label it is given (soft → low,
hard → high, like the glove's per-class current limit) and lifts:

* a soft object squeezed with a hard object's force deforms beyond its crush depth →
  ``"crushed"``;
* a hard (heavy, slippery) object held with a soft object's force slides out of the
  fingers when lifted → ``"slipped"``;
* the force of the right label lifts it cleanly → ``"lifted"``.

:class:`StiffnessGripper` grips objects whose stiffness it knows; for the others it
renders the object from its wrist camera, finds the box with OpenCV edges and contours
(:func:`robots.sim.vision.object_box`, as in the paper) and asks through the same
``ask(image_png, box) -> ticket`` / ``poll(ticket) -> label | None`` pair as the bottle
sorter, then grips with the force for the answer. :func:`grip_report` counts crushes,
slips and lifts by label source (ground truth, the crowd's label, a guess). Against the
platform, ``robots.sim.bottles.platform_callbacks(client, "stiffness")`` gives the pair.
"""

from __future__ import annotations

import contextlib
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Callable, Hashable, Iterator, Sequence  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from robots.sim.vision import Box, encode_png, object_box, pad_box  # noqa: E402

STIFFNESS: tuple[str, ...] = ("soft", "medium", "hard")

FORCES: dict[str, float] = {"soft": 1.5, "medium": 5.0, "hard": 14.0}
"""Closing force (N) per stiffness label: the glove's per-class force limit."""

Ask = Callable[[bytes, Box], Hashable]
Poll = Callable[[Hashable], "str | None"]


@dataclass(frozen=True)
class Material:
    """One stiffness class: spring ``stiffness`` (N/m), ``crush`` depth (m) beyond which
    the object is damaged, ``mass`` (kg), pad ``friction``, ``size`` (half-extents x, y,
    z of the whole object, m) and colour."""

    stiffness: float
    crush: float
    mass: float
    friction: float
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


MATERIALS: dict[str, Material] = {
    "soft": Material(200.0, 0.012, 0.08, 0.8, (0.03, 0.035, 0.03), (0.85, 0.2, 0.15, 1)),
    "medium": Material(700.0, 0.010, 0.25, 0.6, (0.035, 0.03, 0.04), (0.9, 0.75, 0.3, 1)),
    "hard": Material(20000.0, 0.003, 0.6, 0.45, (0.03, 0.03, 0.05), (0.55, 0.58, 0.62, 1)),
}

_DT = 0.002
_SPACING = 0.22
_OPEN = 0.06  # finger gap beyond 0.045 m from the centre when open
_TRAVEL = 0.09  # how far each finger can close


@dataclass
class GripObject:
    """One object on the table; ``stiffness`` is the ground truth."""

    index: int
    name: str
    stiffness: str
    body_id: int
    qpos_adr: int
    slide_qpos: int


@dataclass
class GripOutcome:
    """What one grip did."""

    object: str
    truth: str
    label: str
    source: str
    force: float
    outcome: str
    """``"lifted"``, ``"crushed"`` or ``"slipped"``"""
    max_deformation: float
    """largest compression of the object during the grip, metres"""
    lift_height: float
    """how far the object rose while the wrist rose ``lift`` metres"""
    duration: float
    """simulation seconds of the grip"""
    box: tuple[int, int, int, int] | None = None

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _object_xml(name: str, material: Material, x: float) -> str:
    sx, sy, sz = material.size
    half = sy / 2
    rgba = " ".join(map(str, material.rgba))
    darker = " ".join(f"{c * 0.8:.3f}" for c in material.rgba[:3]) + " 1"
    mass = material.mass / 2
    damping = 1.5 * np.sqrt(material.stiffness * mass)
    return (
        f'<body name="{name}" pos="{x:.3f} 0 {sz:.4f}">'
        "<freejoint/>"
        f'<geom type="box" size="{sx} {half} {sz}" pos="0 {-half} 0" rgba="{rgba}" '
        f'mass="{mass}" friction="{material.friction} 0.01 0.001"/>'
        f'<body name="{name}_b">'
        f'<joint name="{name}_squeeze" type="slide" axis="0 1 0" stiffness="{material.stiffness}" '
        f'damping="{damping:.3f}" range="-0.03 0.002" limited="true"/>'
        f'<geom type="box" size="{sx} {half} {sz}" pos="0 {half} 0" rgba="{darker}" '
        f'mass="{mass}" friction="{material.friction} 0.01 0.001"/>'
        "</body></body>"
    )


@dataclass
class GripperScene:
    """A compiled gripper scene: a row of objects and the gripper above the table."""

    model: mujoco.MjModel
    data: mujoco.MjData
    objects: list[GripObject]
    wrist_mocap: int
    wrist_qpos: int
    fingers: tuple[int, int]
    """qpos addresses of the left and right finger slides"""
    renderer: mujoco.Renderer | None = None
    render_size: tuple[int, int] = (160, 160)

    def reset(self) -> None:
        """Back to the initial state (every object intact and in place)."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    @contextlib.contextmanager
    def isolated(self, obj: GripObject) -> Iterator[None]:
        """Within the block every object but ``obj`` is frozen in place and out of the
        contact computation (huge joint damping, no collisions): they stand 0.22 m apart
        and take no part in a grip, and leaving them out makes each step several times
        cheaper. Restored on exit."""
        model = self.model
        others = [o.body_id for o in self.objects if o.body_id != obj.body_id]
        tree = np.isin(model.body_rootid, others)
        geoms = np.flatnonzero(tree[model.geom_bodyid])
        dofs = np.flatnonzero(tree[model.dof_bodyid])
        saved = (
            model.geom_contype[geoms].copy(),
            model.geom_conaffinity[geoms].copy(),
            model.dof_damping[dofs].copy(),
        )
        model.geom_contype[geoms] = 0
        model.geom_conaffinity[geoms] = 0
        model.dof_damping[dofs] = 1e9
        try:
            yield
        finally:
            model.geom_contype[geoms], model.geom_conaffinity[geoms] = saved[0], saved[1]
            model.dof_damping[dofs] = saved[2]

    def deformation(self, obj: GripObject) -> float:
        """Current compression of ``obj`` in metres (≥ 0)."""
        return max(0.0, -float(self.data.qpos[obj.slide_qpos]))

    def height(self, obj: GripObject) -> float:
        return float(self.data.qpos[obj.qpos_adr + 2])

    def render(self, obj: GripObject) -> NDArray[np.uint8]:
        """RGB ``(h, w, 3)`` from the wrist camera held above ``obj`` (gripper out of
        the way, looking down at an angle)."""
        if self.renderer is None:
            height, width = self.render_size
            self.renderer = mujoco.Renderer(self.model, height, width)
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = self.data.xpos[obj.body_id]
        camera.distance = 0.3
        camera.azimuth = 90.0
        camera.elevation = -60.0
        self.renderer.update_scene(self.data, camera=camera)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        frame: NDArray[np.uint8] = self.renderer.render().copy()
        return frame

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def make_gripper_scene(
    stiffness: Sequence[str] = STIFFNESS, *, render_size: tuple[int, int] = (160, 160)
) -> GripperScene:
    """A table with one object per entry of ``stiffness`` (in a row along x) and a
    parallel gripper on a kinematic (mocap) wrist."""
    if any(kind not in MATERIALS for kind in stiffness):
        raise ValueError(f"stiffness must be among {STIFFNESS}")
    objects_xml = "".join(
        _object_xml(f"object{i}", MATERIALS[kind], i * _SPACING) for i, kind in enumerate(stiffness)
    )
    finger = 'type="box" size="0.03 0.006 0.035" rgba="0.15 0.15 0.17 1" friction="0.1 0.01 0.001"'
    xml = f"""
<mujoco model="stiffness_gripper">
  <option timestep="{_DT}" cone="elliptic" impratio="10"/>
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>
  <worldbody>
    <light pos="0.3 -0.3 1.2" dir="0 0.2 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <geom name="table" type="plane" size="2 1 0.05" rgba="0.93 0.93 0.9 1"/>
    {objects_xml}
    <body name="wrist_target" mocap="true" pos="0 0 0.35"/>
    <body name="wrist" pos="0 0 0.35">
      <freejoint/>
      <geom type="box" size="0.035 0.09 0.012" pos="0 0 0.05" rgba="0.25 0.25 0.28 1"
            contype="0" conaffinity="0" mass="0.5"/>
      <body name="finger_l" pos="0 {-0.045 - _OPEN} 0">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 {_TRAVEL}" damping="4"/>
        <geom {finger} mass="0.05"/>
      </body>
      <body name="finger_r" pos="0 {0.045 + _OPEN} 0">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 {_TRAVEL}" damping="4"/>
        <geom {finger} mass="0.05"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <!-- the wrist follows its kinematic target through a stiff weld, so the fingers
         have real velocities and friction can carry the object -->
    <weld body1="wrist_target" body2="wrist" solref="0.005 1"/>
  </equality>
  <actuator>
    <motor name="close_l" joint="finger_l" ctrlrange="-40 40"/>
    <motor name="close_r" joint="finger_r" ctrlrange="-40 40"/>
  </actuator>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    objects = []
    for i, kind in enumerate(stiffness):
        body = model.body(f"object{i}").id
        joint = model.joint(f"object{i}_squeeze").id
        objects.append(
            GripObject(
                index=i,
                name=f"object{i}",
                stiffness=kind,
                body_id=body,
                qpos_adr=int(model.jnt_qposadr[model.body_jntadr[body]]),
                slide_qpos=int(model.jnt_qposadr[joint]),
            )
        )
    fingers = (
        int(model.jnt_qposadr[model.joint("finger_l").id]),
        int(model.jnt_qposadr[model.joint("finger_r").id]),
    )
    wrist = int(model.body_mocapid[model.body("wrist_target").id])
    wrist_qpos = int(model.jnt_qposadr[model.body_jntadr[model.body("wrist").id]])
    mujoco.mj_forward(model, data)
    return GripperScene(model, data, objects, wrist, wrist_qpos, fingers, render_size=render_size)


class StiffnessGripper:
    """Grip objects with the force of their stiffness label (seed 001 §4.3).

    Parameters
    ----------
    scene : GripperScene
    forces : dict, optional
        Closing force (N) per label; :data:`FORCES` by default.
    ask, poll : callables, optional
        ``ask(image_png, box) -> ticket`` and ``poll(ticket) -> label | None`` for objects
        whose stiffness the gripper does not know.
    lift : float, default 0.12
        How far the wrist rises, metres.
    poll_interval : float, default 0.5
        Simulation seconds between polls while waiting for a label.
    max_wait : float, default 600
    idle : callable ``(seconds) -> None``, optional
        Called while waiting (``time.sleep`` against a real platform).

    Attributes
    ----------
    known : dict
        Object name → stiffness label, filled by answers (and by the caller).
    clock : float
        Simulation seconds spent so far (grips plus waiting for labels).
    current : GripObject or None
        The object being asked about while ``ask`` runs.
    """

    def __init__(
        self,
        scene: GripperScene,
        forces: dict[str, float] | None = None,
        *,
        ask: Ask | None = None,
        poll: Poll | None = None,
        lift: float = 0.12,
        poll_interval: float = 0.5,
        max_wait: float = 600.0,
        idle: Callable[[float], None] | None = None,
    ) -> None:
        self.scene = scene
        self.forces = dict(FORCES if forces is None else forces)
        self.ask = ask
        self.poll = poll
        self.lift = lift
        self.poll_interval = poll_interval
        self.max_wait = max_wait
        self.idle = idle
        self.known: dict[str, str] = {}
        self.clock = 0.0
        self.current: GripObject | None = None
        self.renders = 0

    # -- one grip ---------------------------------------------------------------------------
    def grip(self, obj: GripObject, label: str, *, source: str = "given") -> GripOutcome:
        """Grip ``obj`` with the force for ``label``, lift, hold, and judge the result.

        The scene is reset first, so every grip starts from intact objects in place.
        """
        if label not in self.forces:
            raise ValueError(f"no force for label {label!r}; known: {sorted(self.forces)}")
        with self.scene.isolated(obj):
            outcome = self._grip(obj, label, source)
        self.scene.reset()
        return outcome

    def _grip(self, obj: GripObject, label: str, source: str) -> GripOutcome:
        scene, model, data = self.scene, self.scene.model, self.scene.data
        scene.reset()
        material = MATERIALS[obj.stiffness]
        force = self.forces[label]
        centre = np.array(data.xpos[obj.body_id])
        grasp = np.r_[centre[:2], max(centre[2], 0.045)]  # fingertips clear the table
        above = grasp + [0.0, 0.0, 0.12]
        left, right = model.actuator("close_l").id, model.actuator("close_r").id
        start = float(data.time)
        peak = 0.0

        def run(
            seconds: float,
            wrist: Callable[[float], NDArray[np.float64]] | None = None,
            squeeze: Callable[[float], float] | None = None,
        ) -> None:
            nonlocal peak
            steps = max(1, round(seconds / model.opt.timestep))
            for k in range(1, steps + 1):
                s = k / steps
                if wrist is not None:
                    data.mocap_pos[scene.wrist_mocap] = wrist(s)
                if squeeze is not None:
                    data.ctrl[left] = data.ctrl[right] = squeeze(s)
                mujoco.mj_step(model, data)
                peak = max(peak, scene.deformation(obj))

        data.mocap_pos[scene.wrist_mocap] = above
        data.qpos[scene.wrist_qpos : scene.wrist_qpos + 7] = (*above, 1.0, 0.0, 0.0, 0.0)
        data.ctrl[left] = data.ctrl[right] = -2.0  # fingers held open
        mujoco.mj_forward(model, data)
        run(0.4, lambda s: above + (grasp - above) * s)
        run(0.3, squeeze=lambda s: force * s)  # ramp the closing force
        run(0.3)
        base = scene.height(obj)
        top = grasp + [0.0, 0.0, self.lift]
        run(0.6, lambda s: grasp + (top - grasp) * (3 * s * s - 2 * s**3))
        run(0.6)
        risen = scene.height(obj) - base
        if peak > material.crush:
            outcome = "crushed"
        elif risen < 0.8 * self.lift:
            outcome = "slipped"
        else:
            outcome = "lifted"
        duration = float(data.time) - start
        self.clock += duration
        return GripOutcome(
            object=obj.name,
            truth=obj.stiffness,
            label=label,
            source=source,
            force=force,
            outcome=outcome,
            max_deformation=peak,
            lift_height=risen,
            duration=duration,
        )

    @property
    def now(self) -> float:
        """Simulation seconds spent so far (the robot's clock)."""
        return self.clock

    @property
    def current_truth(self) -> str | None:
        """The true stiffness of the object being asked about (simulated crowds only)."""
        return None if self.current is None else self.current.stiffness

    # -- asking -----------------------------------------------------------------------------
    def request(self, obj: GripObject) -> tuple[Hashable, Box]:
        """Render ``obj``, box it with edges and contours, post the label request."""
        if self.ask is None:
            raise RuntimeError("no ask callback: this gripper cannot ask for labels")
        self.scene.reset()
        image = self.scene.render(obj)
        self.renders += 1
        height, width = image.shape[:2]
        box = object_box(image, prefer="center") or (0, 0, width, height)
        box = pad_box(box, 3, width, height)
        self.current = obj
        try:
            ticket = self.ask(encode_png(image), box)
        finally:
            self.current = None
        return ticket, box

    def handle(
        self,
        objects: Sequence[GripObject],
        *,
        guess: Callable[[GripObject], str] | None = None,
    ) -> list[GripOutcome]:
        """Grip every object with the best label the robot has.

        Objects in :attr:`known` are gripped at once (source ``"known"``). With ``ask``,
        every unknown object is asked about first, then gripped as its label comes back
        (source ``"crowd"``; the label is remembered in :attr:`known`); objects without an
        answer after ``max_wait`` seconds, or all unknown ones without ``ask``, are gripped
        with ``guess(obj)`` (source ``"guess"``, default ``"medium"``: the middle force).
        """
        guess = guess or (lambda obj: "medium")
        outcomes: list[GripOutcome] = []
        pending: dict[str, tuple[GripObject, Hashable, Box, float]] = {}
        for obj in objects:
            if obj.name not in self.known and self.ask is not None:
                ticket, box = self.request(obj)
                pending[obj.name] = (obj, ticket, box, self.clock)
        for obj in objects:
            if obj.name in pending:
                continue
            if obj.name in self.known:
                outcomes.append(self.grip(obj, self.known[obj.name], source="known"))
            else:
                outcomes.append(self.grip(obj, guess(obj), source="guess"))
        while pending:
            if self.poll is None:
                raise RuntimeError("ask without poll: no way to read the answers")
            for name, (obj, ticket, box, asked) in list(pending.items()):
                label = self.poll(ticket)
                if label is None and self.clock - asked < self.max_wait:
                    continue
                del pending[name]
                if label is not None and label in self.forces:
                    self.known[name] = label
                    outcome = self.grip(obj, label, source="crowd")
                else:
                    outcome = self.grip(obj, guess(obj), source="guess")
                outcome.box = box
                outcomes.append(outcome)
            if pending:
                if self.idle is not None:
                    self.idle(self.poll_interval)
                self.clock += self.poll_interval
        return outcomes


@dataclass
class GripReport:
    """Counts of outcomes per label source."""

    outcomes: list[GripOutcome]
    extra: dict[str, Any] = field(default_factory=dict)

    def counts(self) -> dict[str, dict[str, int]]:
        table: dict[str, dict[str, int]] = {}
        for o in self.outcomes:
            row = table.setdefault(o.source, {"lifted": 0, "crushed": 0, "slipped": 0})
            row[o.outcome] += 1
        return table

    def summary(self) -> dict[str, Any]:
        return {"by_source": self.counts(), **self.extra}


def grip_report(
    n_objects: int = 12,
    *,
    random_state: int = 0,
    crowd_accuracy: float = 0.9,
    mean_delay: float = 20.0,
) -> GripReport:
    """Grip a seeded mix of ``n_objects`` objects three ways and count the outcomes per
    label source: ``"truth"`` (the ground-truth label), ``"crowd"`` (asked through
    ``ask``/``poll`` of a :class:`~robots.sim.bottles.SimulatedCrowd` that is right with
    probability ``crowd_accuracy``) and ``"guess"`` (a uniformly drawn label)."""
    from robots.sim.bottles import SimulatedCrowd

    rng = np.random.default_rng(random_state)
    kinds = [str(k) for k in rng.choice(STIFFNESS, n_objects)]
    scene = make_gripper_scene(kinds)
    try:
        truth = StiffnessGripper(scene)
        outcomes = [truth.grip(obj, obj.stiffness, source="truth") for obj in scene.objects]
        asking = StiffnessGripper(scene)
        crowd = SimulatedCrowd(
            mean_delay, accuracy=crowd_accuracy, classes=STIFFNESS, random_state=random_state
        ).attach(asking)
        outcomes += asking.handle(scene.objects)
        guessing = StiffnessGripper(scene)
        outcomes += guessing.handle(scene.objects, guess=lambda obj: str(rng.choice(STIFFNESS)))
    finally:
        scene.close()
    return GripReport(
        outcomes,
        {
            "objects": n_objects,
            "crowd_accuracy": crowd_accuracy,
            "requests": len(crowd.requests),
            "crowd_clock_s": asking.clock,
        },
    )
