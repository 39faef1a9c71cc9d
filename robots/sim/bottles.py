"""PURE of Django: the bottle sorter of seed 001 §4.4 as a MuJoCo robot.

Bottles of three kinds (glass, plastic, can: different shapes, colours and masses) stand
on a table in front of a robot head camera; three open bins, one per kind, stand behind
them. A simulated detector (:class:`Detector`) gives each bottle a class and a confidence,
a seeded noisy function of the true class and the viewing conditions (distance from the
camera, light, occlusion by the bottles in front). :class:`BottleSorter`

* picks and sorts at once every bottle detected with confidence ≥ 0.9 (the paper's rule),
* for the others renders the bottle from its head camera (turned towards it), finds the
  box with :func:`robots.sim.vision.object_box` on the bottle's visible pixels (a
  segmentation render standing in for the robot's depth clustering of the object) and
  posts a label request with the RGB render and that box through the
  pluggable ``ask(image_png, box) -> ticket`` callback, keeps sorting the rest, polls
  ``poll(ticket) -> label | None`` between actions and sorts the bottle into the bin of
  the label when it comes back;
* without ``ask`` it guesses: unsure bottles go to the bin of the detector's class.

The pick is kinematic (the bottle follows the hand: lift, carry over its bin), the drop
is physics: the bottle falls into the bin and lands where contacts put it; a bottle that
ends outside every bin counts as missorted. Times are simulation seconds.

``ask``/``poll`` are what a platform client provides (see ``robots/client.py``:
``request_label`` with the PNG and ``bbox``, then ``label``); :class:`SimulatedCrowd` is
an in-process stand-in that answers after a delay.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Callable, Hashable, Sequence  # noqa: E402
from dataclasses import asdict, dataclass, field  # noqa: E402
from typing import Any, Protocol  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from robots.sim.vision import Box, encode_png, object_box, pad_box  # noqa: E402

CLASSES: tuple[str, ...] = ("glass", "plastic", "can")
"""The bottle kinds, in detector-logit order; each has its bin."""

CONFIDENT = 0.9
"""Seed 001 §4.4: detections at or above this confidence are picked at once."""

Ask = Callable[[bytes, Box], Hashable]
Poll = Callable[[Hashable], "str | None"]


class DetectorLike(Protocol):
    """What the sorter needs of a detector."""

    def detect(self, true_class: str, view: Viewing) -> tuple[str, float]: ...


@dataclass(frozen=True)
class BottleKind:
    """Shape, mass and colour of one kind of bottle (metres, kilograms, RGBA)."""

    radius: float
    height: float
    neck_radius: float
    neck_height: float
    mass: float
    rgba: tuple[float, float, float, float]
    cap_rgba: tuple[float, float, float, float]


KINDS: dict[str, BottleKind] = {
    "glass": BottleKind(0.032, 0.17, 0.012, 0.07, 0.45, (0.10, 0.45, 0.18, 1), (0.7, 0.6, 0.2, 1)),
    "plastic": BottleKind(0.036, 0.16, 0.015, 0.04, 0.04, (0.6, 0.8, 0.95, 1), (0.1, 0.2, 0.9, 1)),
    "can": BottleKind(0.033, 0.12, 0.0, 0.0, 0.35, (0.85, 0.08, 0.08, 1), (0.8, 0.8, 0.82, 1)),
}

HEAD = np.array([0.0, -0.95, 0.75])
"""Position of the robot's head camera (it looks at the table centre)."""

SPOT = np.array([-0.15, 0.05])
"""Where the spot light is centred on the table; light falls off around it."""

_BIN_HALF = 0.16
_BIN_WALL = 0.13
_DT = 0.002


# --- scene ---------------------------------------------------------------------------------


@dataclass
class Bottle:
    """One bottle in the scene; ``kind`` is the ground truth."""

    index: int
    name: str
    kind: str
    body_id: int
    qpos_adr: int
    qvel_adr: int


@dataclass
class BottleScene:
    """A compiled scene: ``model``/``data`` plus where the bottles and bins are."""

    model: mujoco.MjModel
    data: mujoco.MjData
    bottles: list[Bottle]
    bins: dict[str, NDArray[np.float64]]
    hand_mocap: int
    renderer: mujoco.Renderer | None = None
    render_size: tuple[int, int] = (240, 320)

    # -- state ----------------------------------------------------------------------------
    def position(self, bottle: Bottle) -> NDArray[np.float64]:
        """World position ``(3,)`` of the bottle's base."""
        return np.array(self.data.qpos[bottle.qpos_adr : bottle.qpos_adr + 3])

    def bin_of(self, bottle: Bottle) -> str | None:
        """The bin the bottle rests in, or ``None`` (still on the table, or outside)."""
        x, y, z = self.position(bottle)
        for kind, centre in self.bins.items():
            inside = abs(x - centre[0]) < _BIN_HALF and abs(y - centre[1]) < _BIN_HALF
            if inside and z < _BIN_WALL:
                return kind
        return None

    def step(self, seconds: float) -> None:
        """Advance the physics by ``seconds`` (whole time steps)."""
        for _ in range(max(1, round(seconds / self.model.opt.timestep))):
            mujoco.mj_step(self.model, self.data)

    def wait(self, seconds: float, *, rest: float = 1e-3) -> None:
        """Let ``seconds`` pass with nothing moving the scene: physics is stepped until
        every body is at rest (all speeds below ``rest``), then the clock jumps ahead —
        a resting scene would not change anyway."""
        end = self.data.time + seconds
        chunk = 25 * self.model.opt.timestep
        while self.data.time + chunk <= end + 1e-9:
            self.step(chunk)
            if np.abs(self.data.qvel).max(initial=0.0) < rest:
                break
        self.data.time = max(self.data.time, end)

    # -- rendering ------------------------------------------------------------------------
    def _camera(self, lookat: Sequence[float] | NDArray[np.float64] | None, distance: float) -> Any:
        if lookat is None:
            return "head"
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        target = np.asarray(lookat, dtype=np.float64)
        camera.lookat[:] = target
        camera.distance = distance
        offset = target[:2] - HEAD[:2]
        camera.azimuth = float(np.degrees(np.arctan2(offset[1], offset[0])))
        # the head turns and zooms: same viewing angle as from the head itself
        camera.elevation = -float(
            np.degrees(np.arctan2(HEAD[2] - target[2], np.linalg.norm(offset)))
        )
        return camera

    def _renderer(self) -> mujoco.Renderer:
        if self.renderer is None:
            height, width = self.render_size
            self.renderer = mujoco.Renderer(self.model, height, width)
        return self.renderer

    def render(
        self, *, lookat: Sequence[float] | NDArray[np.float64] | None = None, distance: float = 0.6
    ) -> NDArray[np.uint8]:
        """An RGB frame ``(h, w, 3)`` from the head camera; with ``lookat`` the head turns
        towards that point and zooms to ``distance`` metres."""
        renderer = self._renderer()
        renderer.update_scene(self.data, camera=self._camera(lookat, distance))
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        frame: NDArray[np.uint8] = renderer.render().copy()
        return frame

    def render_mask(
        self,
        body_id: int,
        *,
        lookat: Sequence[float] | NDArray[np.float64] | None = None,
        distance: float = 0.6,
    ) -> NDArray[np.uint8]:
        """The visible pixels of body ``body_id`` (255) in the view of :meth:`render`,
        shape ``(h, w)``: a segmentation render, standing in for the robot's depth
        clustering of the object (seed 001 §4.4)."""
        renderer = self._renderer()
        renderer.enable_segmentation_rendering()
        try:
            renderer.update_scene(self.data, camera=self._camera(lookat, distance))
            segmentation = renderer.render()
        finally:
            renderer.disable_segmentation_rendering()
        ids, types = segmentation[..., 0], segmentation[..., 1]
        geoms = np.flatnonzero(self.model.geom_bodyid == body_id)
        hit = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & np.isin(ids, geoms)
        mask: NDArray[np.uint8] = np.where(hit, 255, 0).astype(np.uint8)
        return mask

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def _bottle_xml(name: str, kind: BottleKind, x: float, y: float) -> str:
    parts = [
        f'<body name="{name}" pos="{x:.4f} {y:.4f} 0">',
        "<freejoint/>",
        f'<geom name="{name}_body" type="cylinder" size="{kind.radius} {kind.height / 2}" '
        f'pos="0 0 {kind.height / 2}" rgba="{" ".join(map(str, kind.rgba))}" '
        f'mass="{kind.mass * 0.9:.4f}"/>',
    ]
    top = kind.height
    if kind.neck_height > 0:
        parts.append(
            f'<geom type="cylinder" size="{kind.neck_radius} {kind.neck_height / 2}" '
            f'pos="0 0 {top + kind.neck_height / 2}" rgba="{" ".join(map(str, kind.rgba))}" '
            f'mass="{kind.mass * 0.07:.4f}"/>'
        )
        top += kind.neck_height
        cap_radius = kind.neck_radius * 1.1
    else:
        cap_radius = kind.radius * 0.98
    parts.append(
        f'<geom type="cylinder" size="{cap_radius} 0.006" pos="0 0 {top + 0.006}" '
        f'rgba="{" ".join(map(str, kind.cap_rgba))}" mass="{kind.mass * 0.03:.4f}"/>'
    )
    parts.append("</body>")
    return "".join(parts)


def _bin_xml(kind: str, centre: NDArray[np.float64]) -> str:
    x, y = centre
    h, t, wall = _BIN_HALF, 0.008, _BIN_WALL / 2
    rgba = " ".join(map(str, KINDS[kind].rgba[:3])) + " 0.6"
    walls = [
        (0.0, h + t, h + t, t),
        (0.0, -h - t, h + t, t),
        (h + t, 0.0, t, h + t),
        (-h - t, 0.0, t, h + t),
    ]
    geoms = "".join(
        f'<geom type="box" pos="{dx} {dy} {wall}" size="{sx} {sy} {wall}" rgba="{rgba}"/>'
        for dx, dy, sx, sy in walls
    )
    return f'<body name="bin_{kind}" pos="{x} {y} 0">{geoms}</body>'


def make_bottle_scene(
    n_bottles: int = 9,
    *,
    classes: Sequence[str] | None = None,
    random_state: int | None = 0,
    render_size: tuple[int, int] = (240, 320),
) -> BottleScene:
    """A table with ``n_bottles`` bottles in jittered rows and three bins behind them.

    Parameters
    ----------
    n_bottles : int
        At most 16.
    classes : sequence of str, optional
        The true kind of each bottle; drawn at random (seeded) when omitted.
    random_state : int, optional
        Seeds the kinds and the layout.
    render_size : (height, width)
    """
    if not 1 <= n_bottles <= 16:
        raise ValueError("n_bottles must be between 1 and 16")
    rng = np.random.default_rng(random_state)
    kinds = list(classes) if classes is not None else list(rng.choice(CLASSES, n_bottles))
    if len(kinds) != n_bottles or any(kind not in KINDS for kind in kinds):
        raise ValueError(f"classes must give one of {CLASSES} per bottle")
    columns = 4
    rows = -(-n_bottles // columns)
    cells = [(c, r) for r in range(rows) for c in range(columns)][:n_bottles]
    xy = np.array(
        [(-0.27 + 0.18 * c, -0.32 + 0.15 * r) for c, r in cells], dtype=np.float64
    ) + rng.uniform(-0.025, 0.025, (n_bottles, 2))
    bins = {kind: np.array([-0.4 + 0.4 * i, 0.48]) for i, kind in enumerate(CLASSES)}
    bottles_xml = "".join(
        _bottle_xml(f"bottle{i}", KINDS[kind], x, y)
        for i, (kind, (x, y)) in enumerate(zip(kinds, xy, strict=True))
    )
    bins_xml = "".join(_bin_xml(kind, centre) for kind, centre in bins.items())
    xml = f"""
<mujoco model="bottle_sorter">
  <option timestep="{_DT}"/>
  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default><geom friction="0.8 0.01 0.001" solref="0.004 1"/></default>
  <worldbody>
    <light pos="{SPOT[0]} {SPOT[1]} 1.6" dir="0 0 -1" directional="false"
           cutoff="28" exponent="6" diffuse="0.9 0.9 0.9" castshadow="false"/>
    <geom name="table" type="plane" size="1 1 0.05" rgba="0.62 0.6 0.56 1"/>
    <camera name="head" pos="{HEAD[0]} {HEAD[1]} {HEAD[2]}" xyaxes="1 0 0 0 0.6 0.8" fovy="55"/>
    {bins_xml}
    {bottles_xml}
    <body name="hand" mocap="true" pos="0 0 0.6">
      <geom type="box" size="0.05 0.02 0.015" rgba="0.2 0.2 0.22 1" contype="0" conaffinity="0"/>
      <geom type="box" size="0.006 0.006 0.03" pos="0.04 0 -0.04" rgba="0.2 0.2 0.22 1"
            contype="0" conaffinity="0"/>
      <geom type="box" size="0.006 0.006 0.03" pos="-0.04 0 -0.04" rgba="0.2 0.2 0.22 1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    bottles = []
    for i, kind in enumerate(kinds):
        body = model.body(f"bottle{i}").id
        joint = int(model.body_jntadr[body])
        bottles.append(
            Bottle(
                index=i,
                name=f"bottle{i}",
                kind=kind,
                body_id=body,
                qpos_adr=int(model.jnt_qposadr[joint]),
                qvel_adr=int(model.jnt_dofadr[joint]),
            )
        )
    mujoco.mj_forward(model, data)
    hand = int(model.body_mocapid[model.body("hand").id])
    return BottleScene(model, data, bottles, bins, hand, render_size=render_size)


# --- viewing conditions and the detector ---------------------------------------------------


@dataclass(frozen=True)
class Viewing:
    """How well the head camera sees one bottle."""

    distance: float
    """metres from the camera to the bottle's centre"""
    light: float
    """0..1, 1 under the spot light"""
    occlusion: float
    """0..1, the share of the bottle hidden by bottles in front"""


def viewing_conditions(scene: BottleScene) -> list[Viewing]:
    """:class:`Viewing` of every bottle from the head camera, in the current state.

    Occlusion of bottle ``i`` by a nearer bottle ``j`` is the product of the overlap of
    their horizontal and vertical angular extents seen from the camera (as shares of
    ``i``'s extents), summed over ``j`` and capped at 0.95.
    """
    bases = np.array([scene.position(b) for b in scene.bottles])
    radii = np.array([KINDS[b.kind].radius for b in scene.bottles])
    heights = np.array([KINDS[b.kind].height + KINDS[b.kind].neck_height for b in scene.bottles])
    centres = bases + np.c_[np.zeros((len(radii), 2)), heights / 2]
    offsets = centres - HEAD
    distance = np.linalg.norm(offsets, axis=1)
    ground = np.linalg.norm(offsets[:, :2], axis=1)
    bearing = np.arctan2(offsets[:, 0], offsets[:, 1])
    half_width = np.arcsin(np.clip(radii / distance, 0.0, 1.0))
    bottom = np.arctan2(bases[:, 2] - HEAD[2], ground - radii)  # near rim of the base
    top = np.arctan2(bases[:, 2] + heights - HEAD[2], ground + radii)  # far rim of the top

    def share(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.float64]:
        """Overlap of interval j with interval i, as a share of i's length: (n, n)."""
        overlap = np.minimum(hi[:, None], hi[None, :]) - np.maximum(lo[:, None], lo[None, :])
        result: NDArray[np.float64] = np.clip(overlap, 0.0, None) / (hi - lo)[:, None]
        return result

    in_front = distance[None, :] < distance[:, None]
    hidden = share(bearing - half_width, bearing + half_width) * share(bottom, top) * in_front
    occlusion = np.clip(hidden.sum(axis=1), 0.0, 0.95)
    spot = np.linalg.norm(centres[:, :2] - SPOT, axis=1)
    light = 0.4 + 0.6 * np.exp(-0.5 * (spot / 0.3) ** 2)
    return [
        Viewing(float(d), float(li), float(o))
        for d, li, o in zip(distance, light, occlusion, strict=True)
    ]


class Detector:
    """A simulated object detector: ``(class, confidence)`` from the true class and the
    viewing conditions, seeded.

    The view quality is ``q = light * (1 - occlusion) * exp(-max(0, distance -
    near) / falloff)``; the logits are ``margin * q`` for the true class plus
    ``N(0, noise)`` on every class; the class is the arg-max of their soft-max and the
    confidence its probability. Well-lit, unoccluded, near bottles come out confident and
    right; dim, hidden or far ones unsure and sometimes wrong.

    Parameters
    ----------
    margin, noise, near, falloff : float
    random_state : int, optional
    """

    def __init__(
        self,
        margin: float = 7.0,
        noise: float = 1.5,
        near: float = 0.85,
        falloff: float = 0.8,
        random_state: int | None = 0,
    ) -> None:
        self.margin = margin
        self.noise = noise
        self.near = near
        self.falloff = falloff
        self.random_state = random_state
        self._rng = np.random.default_rng(random_state)

    def quality(self, view: Viewing) -> float:
        """The view quality ``q`` in ``[0, 1]``."""
        far = max(0.0, view.distance - self.near)
        return float(view.light * (1.0 - view.occlusion) * np.exp(-far / self.falloff))

    def detect(self, true_class: str, view: Viewing) -> tuple[str, float]:
        """One detection: ``(class, confidence)``."""
        logits = self.noise * self._rng.standard_normal(len(CLASSES))
        logits[CLASSES.index(true_class)] += self.margin * self.quality(view)
        probabilities = np.exp(logits - logits.max())
        probabilities /= probabilities.sum()
        best = int(np.argmax(probabilities))
        return CLASSES[best], float(probabilities[best])


# --- the sorter ------------------------------------------------------------------------------


@dataclass
class BottleRecord:
    """What happened to one bottle."""

    name: str
    truth: str
    detected: str
    confidence: float
    viewing: dict[str, float]
    source: str = ""
    """``"detector"`` (confident), ``"crowd"`` (label came back), ``"guess"`` (unsure,
    no people or no answer in time)"""
    label: str | None = None
    """the class the robot sorted by (a crowd label that names no bin leaves the bottle
    on the table)"""
    asked_at: float | None = None
    answered_at: float | None = None
    sorted_at: float | None = None
    landed_in: str | None = None
    box: tuple[int, int, int, int] | None = None

    @property
    def correct(self) -> bool:
        return self.landed_in == self.truth


@dataclass
class SortReport:
    """Outcome of one sorting run; times in simulation seconds from the first look."""

    mode: str
    records: list[BottleRecord]
    actions: int = 0
    renders: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def accuracy(self) -> float:
        """Share of bottles that ended in the bin of their true kind."""
        return float(np.mean([r.correct for r in self.records])) if self.records else 0.0

    @property
    def n_asked(self) -> int:
        return sum(r.asked_at is not None for r in self.records)

    @property
    def latencies(self) -> NDArray[np.float64]:
        """Time at which each sorted bottle came to rest in a bin, shape ``(n_sorted,)``."""
        return np.array([r.sorted_at for r in self.records if r.sorted_at is not None])

    @property
    def makespan(self) -> float:
        return float(self.latencies.max()) if self.latencies.size else 0.0

    def summary(self) -> dict[str, Any]:
        """The report as plain JSON-ready numbers."""
        latencies = self.latencies
        asked = [r for r in self.records if r.asked_at is not None]
        return {
            "mode": self.mode,
            "bottles": len(self.records),
            "accuracy": self.accuracy,
            "asked": self.n_asked,
            "confident": sum(r.source == "detector" for r in self.records),
            "accuracy_confident": _share(
                [r.correct for r in self.records if r.source == "detector"]
            ),
            "accuracy_unsure": _share(
                [r.correct for r in self.records if r.confidence < CONFIDENT]
            ),
            "mean_latency_s": float(latencies.mean()) if latencies.size else None,
            "makespan_s": self.makespan,
            "mean_label_wait_s": _mean(
                [
                    r.answered_at - r.asked_at
                    for r in asked
                    if r.answered_at is not None and r.asked_at is not None
                ]
            ),
            "actions": self.actions,
            "renders": self.renders,
            **self.extra,
        }

    def as_dict(self) -> dict[str, Any]:
        return {"summary": self.summary(), "bottles": [asdict(r) for r in self.records]}


def _share(values: list[bool]) -> float | None:
    return float(np.mean(values)) if values else None


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


class BottleSorter:
    """Sort the bottles of a :class:`BottleScene` into their bins (seed 001 §4.4).

    Parameters
    ----------
    scene : BottleScene
    detector : DetectorLike, optional
        Anything with ``detect(true_class, viewing) -> (class, confidence)``; a seeded
        :class:`Detector` by default.
    ask : callable ``(image_png, box) -> ticket``, optional
        Posts a label request; without it unsure bottles are guessed.
    poll : callable ``(ticket) -> label | None``, optional
        The label once people answered, else ``None``. Required with ``ask``.
    threshold : float, default 0.9
        Confidence at or above which the robot trusts the detector.
    poll_interval : float, default 0.5
        Simulation seconds the robot idles between polls when nothing else is left to do.
    max_wait : float, default 600
        Simulation seconds after which an unanswered bottle is guessed.
    idle : callable ``(seconds) -> None``, optional
        Called whenever the robot idles (e.g. ``time.sleep`` against a real platform).
    speed : float, default 1.0
        Hand speed in metres per simulation second.

    Attributes
    ----------
    current : BottleRecord or None
        The bottle being asked about while ``ask`` runs (simulated crowds read the truth
        from it; a real platform never needs it).
    """

    def __init__(
        self,
        scene: BottleScene,
        detector: DetectorLike | None = None,
        *,
        ask: Ask | None = None,
        poll: Poll | None = None,
        threshold: float = CONFIDENT,
        poll_interval: float = 0.5,
        max_wait: float = 600.0,
        idle: Callable[[float], None] | None = None,
        speed: float = 1.0,
    ) -> None:
        if (ask is None) != (poll is None):
            raise ValueError("give both ask and poll, or neither")
        self.scene = scene
        self.detector: DetectorLike = detector if detector is not None else Detector()
        self.ask = ask
        self.poll = poll
        self.threshold = threshold
        self.poll_interval = poll_interval
        self.max_wait = max_wait
        self.idle = idle
        self.speed = speed
        self.current: BottleRecord | None = None
        self.actions = 0
        self.renders = 0

    @property
    def now(self) -> float:
        """Simulation time in seconds."""
        return float(self.scene.data.time)

    @property
    def current_truth(self) -> str | None:
        """The true kind of the bottle being asked about (simulated crowds only)."""
        return None if self.current is None else self.current.truth

    # -- the loop ---------------------------------------------------------------------------
    def run(self) -> SortReport:
        """Look once, then sort every bottle; returns the :class:`SortReport`."""
        scene = self.scene
        start = self.now
        records: list[BottleRecord] = []
        ready: list[int] = []
        pending: dict[int, Hashable] = {}
        for bottle, view in zip(scene.bottles, viewing_conditions(scene), strict=True):
            detected, confidence = self.detector.detect(bottle.kind, view)
            records.append(
                BottleRecord(bottle.name, bottle.kind, detected, confidence, asdict(view))
            )
        # confident ones first, in order; unsure ones are asked about right away
        for i, record in enumerate(records):
            if record.confidence >= self.threshold:
                record.source, record.label = "detector", record.detected
                ready.append(i)
        for i, record in enumerate(records):
            if record.confidence >= self.threshold:
                continue
            if self.ask is None:
                record.source, record.label = "guess", record.detected
                ready.append(i)
            else:
                pending[i] = self._ask(scene.bottles[i], record)
        while ready or pending:
            self._collect(records, pending, ready)
            if ready:
                i = ready.pop(0)
                self._pick_and_drop(scene.bottles[i], records[i])
            elif pending:
                self._idle(self.poll_interval)
                for i in [
                    i for i in pending if self.now - (records[i].asked_at or 0) > self.max_wait
                ]:
                    del pending[i]
                    records[i].source, records[i].label = "guess", records[i].detected
                    ready.append(i)
        for record in records:
            for key in ("asked_at", "answered_at", "sorted_at"):
                value = getattr(record, key)
                if value is not None:
                    setattr(record, key, value - start)
        return SortReport(
            mode="ask" if self.ask is not None else "guess",
            records=records,
            actions=self.actions,
            renders=self.renders,
        )

    def _ask(self, bottle: Bottle, record: BottleRecord) -> Hashable:
        """Turn the head to the bottle, render it, box it, post the label request."""
        lookat = self.scene.position(bottle) + [0.0, 0.0, KINDS[bottle.kind].height / 2]
        image = self.scene.render(lookat=lookat)
        mask = self.scene.render_mask(bottle.body_id, lookat=lookat)
        self.renders += 2
        height, width = image.shape[:2]
        box = object_box(mask, dilate=1, min_area=4) or (0, 0, width, height)
        box = pad_box(box, 4, width, height)
        record.box = box
        record.asked_at = self.now
        self.current = record
        assert self.ask is not None
        try:
            ticket = self.ask(encode_png(image), box)
        finally:
            self.current = None
        return ticket

    def _collect(
        self, records: list[BottleRecord], pending: dict[int, Hashable], ready: list[int]
    ) -> None:
        if self.poll is None:
            return
        for i, ticket in list(pending.items()):
            label = self.poll(ticket)
            if label is None:
                continue
            del pending[i]
            records[i].answered_at = self.now
            records[i].source, records[i].label = "crowd", str(label)
            if label in self.scene.bins:
                ready.append(i)

    def _idle(self, seconds: float) -> None:
        if self.idle is not None:
            self.idle(seconds)
        self.scene.wait(seconds)

    # -- motion -----------------------------------------------------------------------------
    def _pick_and_drop(self, bottle: Bottle, record: BottleRecord) -> None:
        """Hand to the bottle, lift it, carry it over the bin of ``record.label``, let go
        from above the bin's contents, and wait until it rests (physics)."""
        scene, data = self.scene, self.scene.data
        assert record.label is not None
        grip = KINDS[bottle.kind].height * 0.8  # hand height above the bottle's base
        base = scene.position(bottle)
        hand = np.array(data.mocap_pos[scene.hand_mocap])
        spot, floor = self._drop_spot(record.label)
        lift = 0.30  # the carried bottle's base clears every standing bottle
        above_base = np.r_[base[:2], lift + grip]
        above_bin = np.r_[spot, lift + grip]
        release = np.r_[spot, floor + grip]
        self._move_hand(hand, above_base, None)
        self._move_hand(above_base, base + [0.0, 0.0, grip], None)
        self._move_hand(base + [0.0, 0.0, grip], above_base, (bottle, grip))
        self._move_hand(above_base, above_bin, (bottle, grip))
        self._move_hand(above_bin, release, (bottle, grip))
        # let go just above the bin's contents: the bottle drops and settles
        dof = slice(bottle.qvel_adr, bottle.qvel_adr + 6)
        data.qvel[dof] = 0.0
        self._move_hand(release, above_bin, None)
        for _ in range(40):
            scene.step(0.05)
            if np.abs(data.qvel[dof]).max() < 0.02:
                break
        record.sorted_at = self.now
        record.landed_in = scene.bin_of(bottle)
        self.actions += 1

    def _drop_spot(self, label: str) -> tuple[NDArray[np.float64], float]:
        """Where in the bin of ``label`` to let go: the spot of a 3 × 3 grid farthest from
        the bottles already in it, and the height (of the carried bottle's base) that
        clears the contents near that spot by 2 cm."""
        scene = self.scene
        centre = scene.bins[label]
        grid = np.linspace(-0.08, 0.08, 3)
        spots = centre + np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
        inside = [b for b in scene.bottles if scene.bin_of(b) == label]
        if not inside:
            return centre.copy(), 0.01
        held = np.array([scene.data.xipos[b.body_id][:2] for b in inside])
        gaps = np.linalg.norm(spots[:, None, :] - held[None, :, :], axis=2).min(axis=1)
        spot = spots[int(np.argmax(gaps))]
        model, data = scene.model, scene.data
        bodies = [b.body_id for b in inside]
        geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies))
        near = np.linalg.norm(data.geom_xpos[geoms, :2] - spot, axis=1) < 0.12
        tops = data.geom_xpos[geoms, 2] + model.geom_rbound[geoms]
        floor = float(tops[near].max()) + 0.02 if near.any() else 0.01
        return spot, floor

    def _move_hand(
        self,
        start: NDArray[np.float64],
        end: NDArray[np.float64],
        carrying: tuple[Bottle, float] | None,
    ) -> None:
        """Move the hand in a straight line at ``speed``; a carried bottle follows it
        kinematically (upright, its velocity set so contacts see it move)."""
        scene, data = self.scene, self.scene.data
        timestep = scene.model.opt.timestep
        length = float(np.linalg.norm(end - start))
        steps = max(1, int(np.ceil(length / self.speed / timestep)))
        velocity = (end - start) / (steps * timestep)
        for k in range(1, steps + 1):
            point = start + (end - start) * (k / steps)
            data.mocap_pos[scene.hand_mocap] = point
            if carrying is not None:
                bottle, grip_height = carrying
                adr, dof = bottle.qpos_adr, bottle.qvel_adr
                data.qpos[adr : adr + 3] = point - [0.0, 0.0, grip_height]
                data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
                data.qvel[dof : dof + 3] = velocity
                data.qvel[dof + 3 : dof + 6] = 0.0
            mujoco.mj_step(scene.model, data)


# --- a stand-in crowd --------------------------------------------------------------------------


class SimulatedCrowd:
    """In-process ``ask``/``poll`` for a simulated robot: people answer each request
    after a random delay (simulation seconds) with the true class, or with another of
    ``classes`` with probability ``1 - accuracy``.

    The delay is ``min_delay`` plus an exponential with mean ``mean_delay`` (seed 001's
    linear matching model: a request needs a few matches, each arriving at a rate). The
    crowd reads the robot's clock (``robot.now``) and, while ``ask`` runs, the truth of
    the object asked about (``robot.current_truth``) — standing in for people looking
    at the image. ``crowd.attach(robot)`` plugs it into the robot's ``ask``/``poll``.

    Attributes
    ----------
    requests : list of (image_png, box)
        Every request received.
    """

    def __init__(
        self,
        mean_delay: float = 20.0,
        min_delay: float = 5.0,
        accuracy: float = 0.97,
        classes: Sequence[str] = CLASSES,
        random_state: int | None = 0,
    ) -> None:
        self.mean_delay = mean_delay
        self.min_delay = min_delay
        self.accuracy = accuracy
        self.classes = tuple(classes)
        self.random_state = random_state
        self._rng = np.random.default_rng(random_state)
        self._robot: Any = None
        self._tickets: dict[int, tuple[float, str]] = {}
        self.requests: list[tuple[bytes, Box]] = []

    def attach(self, robot: Any) -> SimulatedCrowd:
        robot.ask, robot.poll = self.ask, self.poll
        self._robot = robot
        return self

    def ask(self, image_png: bytes, box: Box) -> int:
        truth = None if self._robot is None else self._robot.current_truth
        if truth is None:
            raise RuntimeError("attach the crowd to a robot that is asking")
        answer = str(truth)
        if self._rng.random() >= self.accuracy:
            answer = str(self._rng.choice([c for c in self.classes if c != truth]))
        due = self._robot.now + self.min_delay + self._rng.exponential(self.mean_delay)
        ticket = len(self._tickets)
        self._tickets[ticket] = (due, answer)
        self.requests.append((image_png, box))
        return ticket

    def poll(self, ticket: Hashable) -> str | None:
        if not isinstance(ticket, int) or ticket not in self._tickets:
            raise KeyError(ticket)
        due, label = self._tickets[ticket]
        return label if self._robot.now >= due else None


class LabelClient(Protocol):
    """The part of :class:`robots.client.Client` the callbacks use."""

    def request_label(self, **fields: Any) -> dict[str, Any]: ...

    def label(self, label_id: int) -> dict[str, Any]: ...


def platform_callbacks(
    client: LabelClient, attribute_group: str | int, **request_options: Any
) -> tuple[Ask, Poll]:
    """``ask``/``poll`` that go to the platform over HTTP through the SDK client.

    ``ask`` uploads the render with the box as a label request of ``attribute_group``
    (e.g. ``"bottle kind"`` with attributes glass/plastic/can, or ``"stiffness"``);
    ``request_options`` are passed on (``hints``, ``min_matches``, ``accept_confidence``,
    ``callback_url``). ``poll`` returns the accepted attribute's name, or ``None`` while
    the request is open (or after it was withdrawn: the robot then guesses after its
    ``max_wait``).
    """
    import io

    def ask(image_png: bytes, box: Box) -> Hashable:
        upload = io.BytesIO(image_png)
        upload.name = "robot-view.png"
        created = client.request_label(
            attribute_group=attribute_group, bbox=list(box), image=upload, **request_options
        )
        return int(created["id"])

    def poll(ticket: Hashable) -> str | None:
        assert isinstance(ticket, int)
        label = client.label(ticket)
        if label.get("status") == "accepted" and label.get("attribute"):
            return str(label["attribute"])
        return None

    return ask, poll


def compare_with_and_without_people(
    n_bottles: int = 12,
    *,
    random_state: int = 0,
    mean_delay: float = 20.0,
    crowd_accuracy: float = 0.97,
) -> dict[str, dict[str, Any]]:
    """Sort the same scene with the same detections twice: unsure bottles guessed, and
    asked of a :class:`SimulatedCrowd`. Returns both :meth:`SortReport.summary`."""
    summaries: dict[str, dict[str, Any]] = {}
    for mode in ("guess", "ask"):
        scene = make_bottle_scene(n_bottles, random_state=random_state)
        sorter = BottleSorter(scene, Detector(random_state=random_state))
        if mode == "ask":
            SimulatedCrowd(mean_delay, accuracy=crowd_accuracy, random_state=random_state).attach(
                sorter
            )
        try:
            summaries[mode] = sorter.run().summary()
        finally:
            scene.close()
    return summaries
