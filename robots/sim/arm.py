"""The block-building robot of seed 000 (the Gambit arm, section III-A), simulated in MuJoCo.

A 9 x 9 tabletop of 4.6 cm cells (41.4 cm square, as in the paper) and Primo-like blocks
with a 4.6 cm x 4.6 cm footprint in four colours (cell codes 1 red, 2 yellow, 3 green,
4 blue; 0 is an empty cell; 15 blocks per colour). The blocks are 5.8 cm tall (seed 000,
footnote 1) and their edges carry a 3 mm chamfer, as moulded plastic blocks do.

The robot is a Cartesian gantry: a bridge on two rails carries a gripper, driven as a
MuJoCo mocap body (position controlled, kinematic). Picking is a weld constraint between
the gripper and the block (a firm grasp; the fingers are drawn but do not collide), so
the *held block* is a dynamic body pulled along by a stiff but finite spring: it collides
with the blocks already on the table and pushes them. A human hands the next block to
the robot (seed 000, footnote 2): a block of the needed colour is moved from the supply
rack beside the table onto the dispenser pad, the gripper picks it there, carries it over
the table at a safe height and lowers it into its cell.

Placement noise (the paper: "inverse kinematics ... results in less precision near the
boundaries of the robot's workspace than near the center")
-----------------------------------------------------------------------------------------
When it moves to a cell centre ``(x, y)`` the gripper actually goes to
``(x, y) + e`` with yaw error ``theta``, drawn independently per placement::

    b      = max(|x|, |y|) / (4 * CELL)                   # 0 at the centre cell, 1 on the outer ring
    sigma  = sigma_centre + (sigma_edge - sigma_centre) * b ** power
    e      ~ N(0, sigma^2 I_2)
    theta  ~ N(0, (yaw_centre + (yaw_edge - yaw_centre) * b ** power)^2)

(``b`` is the Chebyshev closeness to the boundary that ``robots.imitation.search`` uses for
``d_b``, evaluated at the commanded point.) Defaults: sigma 1 mm at the centre to 4 mm on
the outer ring, yaw 0.5 deg to 3 deg, power 2 (see :class:`NoiseModel`).

Neighbours
----------
Cells are exactly one block wide, so a block placed next to another one has no clearance:
any error towards the neighbour makes the descending block meet it. There is no rule for
that; MuJoCo's contacts decide. A small overlap lands on the chamfers, whose slanted
contact pushes the neighbour sideways (a *knock*, which can also tip it); a large one
lands the block on the neighbour's top, the gripper feels the stall (the held block lags
its target by more than ``stall``) and lets go, and the block falls off the edge.
Friction is that of smooth plastic (0.3 block on block, 0.35 block on table), so a small
push slides a neighbour by about the overlap; pushed harder or higher, tall blocks tip.
Bodies at rest sleep (MuJoCo's island sleeping) and wake on contact, so a step costs
little however many blocks stand still.

Outcome
-------
A block succeeds when its final centre is within ``tolerance`` (default 8 mm) of its
cell centre, its tilt is under ``max_tilt_deg`` (default 10 deg) and it stands on the
table (not on another block); a model succeeds when all its blocks do, measured after
the last block has settled (so knocks by later blocks count).

Rendering is offscreen (:meth:`BlockArm.render`); with no ``DISPLAY`` and ``MUJOCO_GL``
unset, importing this module sets ``MUJOCO_GL=egl`` (Mesa renders on the CPU).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # headless: offscreen OpenGL through EGL (Mesa on a CPU)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

__all__ = [
    "BLOCK_HEIGHT",
    "CELL",
    "COLOURS",
    "BlockArm",
    "BlockResult",
    "BuildReport",
    "NoiseModel",
    "build_order",
    "cell_centre",
    "scene_xml",
]

#: Side of a grid cell and of a block's footprint, metres (seed 000, footnote 1).
CELL = 0.046
#: Height of a block, metres (seed 000, footnote 1).
BLOCK_HEIGHT = 0.058
#: Cells per side of the tabletop grid.
SIDE = 9
#: Colour names in cell-code order (code 1..4).
COLOURS = ("red", "yellow", "green", "blue")
#: Blocks of each colour in the supply (seed 000, section III-C).
MAX_PER_COLOUR = 15

_HX = CELL / 2
_HZ = BLOCK_HEIGHT / 2
_CHAMFER = 0.003
_RGBA = {
    "red": (0.85, 0.08, 0.08, 1),
    "yellow": (0.95, 0.82, 0.05, 1),
    "green": (0.05, 0.62, 0.15, 1),
    "blue": (0.08, 0.22, 0.88, 1),
}
_DISPENSER = (0.0, -0.30)
_TRAVEL_BOTTOM = 0.085  # height of a carried block's bottom face while travelling
_RELEASE_BOTTOM = 0.0007  # the block is let go this high above the table
_GRID_HALF = SIDE * CELL / 2

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def cell_centre(cell: int) -> tuple[float, float]:
    """Table coordinates (x, y) in metres of a cell's centre.

    Cell ``r * 9 + c`` (row-major, as the grids): row 0 is the far row (+y, away from the
    dispenser), column 0 the left one (-x); the centre cell 40 is at the origin.
    """
    r, c = divmod(int(cell), SIDE)
    return ((c - 4) * CELL, (4 - r) * CELL)


def build_order(grid: Sequence[int] | NDArray[Any]) -> list[int]:
    """Cells of a grid's blocks in the order the robot places them.

    Rows far to near (row 0 first), each row left to right: the carried block never passes
    low over a block placed before it, and every block after the first row is lowered next
    to blocks already standing behind it.
    """
    g = _as_grid(grid)
    return [int(i) for i in np.flatnonzero(g)]


def _as_grid(grid: Sequence[int] | NDArray[Any]) -> IntArray:
    arr = np.asarray(grid)
    if arr.shape == (SIDE, SIDE):
        arr = arr.reshape(-1)
    if arr.shape != (SIDE * SIDE,):
        raise ValueError(f"a grid has 81 cells (9 x 9), got shape {arr.shape}")
    if not np.all(np.equal(np.mod(arr, 1), 0)):
        raise ValueError("grid cells must be integer codes 0..4")
    g = arr.astype(np.int64)
    if g.min() < 0 or g.max() > len(COLOURS):
        raise ValueError("cell codes must lie in 0..4 (0 empty, 1 red, 2 yellow, 3 green, 4 blue)")
    counts = np.bincount(g, minlength=len(COLOURS) + 1)[1:]
    if counts.max() > MAX_PER_COLOUR:
        raise ValueError(f"at most {MAX_PER_COLOUR} blocks of one colour, got {counts.tolist()}")
    return g


# -- the scene ----------------------------------------------------------------------------------


def _block_vertices() -> str:
    """Vertices of a box with chamfered edges (MuJoCo collides with their convex hull)."""
    a, b, c = _HX, _HX, _HZ
    k = _CHAMFER
    pts = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                pts += [
                    (sx * a, sy * (b - k), sz * (c - k)),
                    (sx * (a - k), sy * b, sz * (c - k)),
                    (sx * (a - k), sy * (b - k), sz * c),
                ]
    return " ".join(f"{v:.5f}" for p in pts for v in p)


def _rack_positions(supply: int) -> list[tuple[float, float]]:
    """Resting spots of the supply blocks: one 3-wide column per colour, red and yellow left
    of the table, green and blue right of it, 1.4 cm apart (they never touch)."""
    pitch = 0.06
    spots = []
    for k in range(len(COLOURS)):
        side = -1 if k < 2 else 1
        x0 = side * (0.27 + (k % 2) * 3 * pitch)
        for j in range(supply):
            col, row = divmod(j, 5)
            spots.append((x0 + side * col * pitch, 0.12 - row * pitch))
    return spots


def scene_xml(supply: int = MAX_PER_COLOUR, *, timestep: float = 0.002, sleep: bool = True) -> str:
    """The MJCF of the scene: table, grid, gantry, gripper, dispenser and ``4 * supply`` blocks.

    Block ``k * supply + j`` is the j-th block of colour ``k + 1``; body names are
    ``block_<i>``, the gripper weld to block i is the equality ``grip_<i>``. With ``sleep``
    MuJoCo stops integrating bodies at rest (the supply rack, finished parts of the model)
    until something touches them, which makes a step several times cheaper.
    """
    if not 1 <= supply <= MAX_PER_COLOUR:
        raise ValueError(f"supply must lie in 1..{MAX_PER_COLOUR}")
    lines = []
    for i in range(SIDE + 1):
        o = -_GRID_HALF + i * CELL
        lines.append(
            f'<geom class="vis" type="box" size="0.0007 {_GRID_HALF:.4f} 0.0002" '
            f'pos="{o:.4f} 0 0.0002" rgba="0.35 0.35 0.38 1"/>'
        )
        lines.append(
            f'<geom class="vis" type="box" size="{_GRID_HALF:.4f} 0.0007 0.0002" '
            f'pos="0 {o:.4f} 0.0002" rgba="0.35 0.35 0.38 1"/>'
        )
    blocks = []
    welds = []
    for i, (x, y) in enumerate(_rack_positions(supply)):
        colour = COLOURS[i // supply]
        rgba = " ".join(str(v) for v in _RGBA[colour])
        blocks.append(
            f'<body name="block_{i}" pos="{x:.4f} {y:.4f} {_HZ:.4f}">'
            f'<freejoint name="block_{i}"/>'
            f'<geom class="block" name="block_{i}" type="mesh" mesh="block" rgba="{rgba}"/>'
            "</body>"
        )
        welds.append(
            f'<weld name="grip_{i}" body1="gripper" body2="block_{i}" active="false" '
            f'relpose="0 0 {-_HZ:.4f} 1 0 0 0" solref="0.006 1"/>'
        )
    fx, fy = _DISPENSER
    return f"""
<mujoco model="block_arm">
  <compiler angle="radian"/>
  <option timestep="{timestep}" cone="elliptic" impratio="3">
    <flag multiccd="enable" sleep="{"enable" if sleep else "disable"}"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <asset>
    <mesh name="block" vertex="{_block_vertices()}"/>
    <texture name="sky" type="skybox" builtin="flat" rgb1="0.92 0.93 0.95" width="8" height="8"/>
  </asset>
  <default>
    <default class="vis"><geom contype="0" conaffinity="0" group="1"/></default>
    <default class="block"><geom mass="0.03" friction="0.3 0.005 0.0001" condim="4"
      solref="0.004 1"/></default>
  </default>
  <worldbody>
    <light pos="0 -0.2 1.5" dir="0 0.15 -1" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"
      castshadow="false"/>
    <camera name="overview" pos="0 -0.8 0.9" xyaxes="1 0 0 0 0.748 0.664" fovy="48"/>
    <camera name="top" pos="0 0 0.95" xyaxes="1 0 0 0 1 0" fovy="33"/>
    <geom name="table" type="plane" size="0.8 0.5 0.01" rgba="0.72 0.62 0.48 1"
      friction="0.35 0.005 0.0001"/>
    <geom class="vis" type="box" size="{_GRID_HALF:.4f} {_GRID_HALF:.4f} 0.0001"
      pos="0 0 0.0001" rgba="0.8 0.8 0.78 1"/>
    {"".join(lines)}
    <geom class="vis" type="cylinder" size="0.035 0.0003" pos="{fx} {fy} 0.0003"
      rgba="0.3 0.3 0.3 1"/>
    <geom class="vis" type="box" size="0.012 0.012 0.14" pos="-0.36 -0.36 0.14" rgba=".25 .25 .28 1"/>
    <geom class="vis" type="box" size="0.012 0.012 0.14" pos="0.36 -0.36 0.14" rgba=".25 .25 .28 1"/>
    <geom class="vis" type="box" size="0.012 0.012 0.14" pos="-0.36 0.36 0.14" rgba=".25 .25 .28 1"/>
    <geom class="vis" type="box" size="0.012 0.012 0.14" pos="0.36 0.36 0.14" rgba=".25 .25 .28 1"/>
    <geom class="vis" type="box" size="0.012 0.37 0.012" pos="-0.36 0 0.29" rgba=".3 .3 .33 1"/>
    <geom class="vis" type="box" size="0.012 0.37 0.012" pos="0.36 0 0.29" rgba=".3 .3 .33 1"/>
    <body name="bridge" mocap="true" pos="0 {fy} 0.29">
      <geom class="vis" type="box" size="0.37 0.012 0.01" rgba=".45 .45 .5 1"/>
    </body>
    <body name="gripper" mocap="true" pos="{fx} {fy} {_TRAVEL_BOTTOM + BLOCK_HEIGHT:.4f}">
      <geom class="vis" type="box" size="0.03 0.014 0.006" pos="0 0 0.012" rgba=".2 .2 .22 1"/>
      <geom class="vis" type="cylinder" size="0.006 0.1" pos="0 0 0.11" rgba=".6 .6 .65 1"/>
      <geom class="vis" type="box" size="0.003 0.01 0.016" pos="{-_HX - 0.003:.4f} 0 -0.004"
        rgba=".2 .2 .22 1"/>
      <geom class="vis" type="box" size="0.003 0.01 0.016" pos="{_HX + 0.003:.4f} 0 -0.004"
        rgba=".2 .2 .22 1"/>
    </body>
    {"".join(blocks)}
  </worldbody>
  <equality>{"".join(welds)}</equality>
</mujoco>
"""


# -- noise --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseModel:
    """Placement error of the gripper, growing towards the workspace boundary.

    Parameters
    ----------
    sigma_centre, sigma_edge : float
        Standard deviation (metres, per axis) of the position error at the centre cell
        and on the outermost ring.
    yaw_centre_deg, yaw_edge_deg : float
        Standard deviation of the yaw error (degrees), centre and outer ring.
    power : float
        Shape of the growth: ``sigma(b) = sigma_centre + (sigma_edge - sigma_centre) b**power``.
    """

    sigma_centre: float = 0.001
    sigma_edge: float = 0.004
    yaw_centre_deg: float = 0.5
    yaw_edge_deg: float = 3.0
    power: float = 2.0

    @staticmethod
    def closeness(xy: Sequence[float] | FloatArray) -> float:
        """Chebyshev closeness of a table point to the boundary: 0 at the centre, 1 on the
        outer ring's centres (more beyond)."""
        return float(max(abs(xy[0]), abs(xy[1])) / (4 * CELL))

    def sigmas(self, xy: Sequence[float] | FloatArray) -> tuple[float, float]:
        """(position sigma in metres, yaw sigma in radians) at a commanded point."""
        g = self.closeness(xy) ** self.power
        pos = self.sigma_centre + (self.sigma_edge - self.sigma_centre) * g
        yaw = self.yaw_centre_deg + (self.yaw_edge_deg - self.yaw_centre_deg) * g
        return pos, float(np.deg2rad(yaw))

    def sample(
        self, xy: Sequence[float] | FloatArray, rng: np.random.Generator
    ) -> tuple[FloatArray, float]:
        """One draw of (position error (2,), yaw error) at ``xy``."""
        pos, yaw = self.sigmas(xy)
        err: FloatArray = rng.normal(0.0, pos, size=2)
        return err, float(rng.normal(0.0, yaw))


# -- reports ------------------------------------------------------------------------------------


@dataclass
class BlockResult:
    """One block of a build.

    ``displacement`` is the final distance (metres) of the block's centre from its cell
    centre; ``placement_error`` the same right after its own placement had settled (before
    later blocks could knock it); ``commanded_error`` the sampled gripper error;
    ``stalled`` whether the descent was stopped by contact; ``time`` the simulated seconds
    of its pick-and-place cycle.
    """

    cell: int
    colour: int
    target_xy: tuple[float, float]
    final_xy: tuple[float, float] = (0.0, 0.0)
    placed_xy: tuple[float, float] = (0.0, 0.0)
    displacement: float = 0.0
    placement_error: float = 0.0
    commanded_error: float = 0.0
    tilt_deg: float = 0.0
    height: float = 0.0
    upright: bool = True
    stalled: bool = False
    success: bool = False
    time: float = 0.0


@dataclass
class BuildReport:
    """Outcome of building one model (:meth:`BlockArm.build`); ``to_dict()`` is JSON-ready."""

    grid: list[int]
    built_grid: list[int]
    blocks: list[BlockResult] = field(default_factory=list)
    n_blocks: int = 0
    n_success: int = 0
    max_displacement: float = 0.0
    mean_displacement: float = 0.0
    success: bool = False
    grid_matches: bool = False
    sim_time: float = 0.0
    wall_time: float = 0.0
    seed: int | None = None
    tolerance: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain types only (lists, floats, ints, bools), ready for ``json.dumps``."""
        out: dict[str, Any] = json.loads(json.dumps(asdict(self)))
        return out

    def to_outcome(self) -> dict[str, Any]:
        """:meth:`to_dict` as a robot job's outcome: per block only what a user reads
        (cell, colour, success, displacement in mm, stalled, upright, time), so a model of
        60 blocks stays well under the job API's size limit."""
        out = self.to_dict()
        out["blocks"] = [
            {
                "cell": b.cell,
                "colour": b.colour,
                "success": b.success,
                "displacement_mm": round(1000 * b.displacement, 2),
                "stalled": b.stalled,
                "upright": b.upright,
                "time": round(b.time, 3),
            }
            for b in self.blocks
        ]
        return out


# -- the robot ----------------------------------------------------------------------------------


class BlockArm:
    """A gantry robot that builds 9 x 9 block models on a simulated table.

    Parameters
    ----------
    seed : int or None
        Seed of the placement noise; a fixed seed replays a build exactly.
    noise : NoiseModel, optional
        The placement error model (defaults documented in :class:`NoiseModel`).
    tolerance : float, default=0.008
        Largest final displacement (metres) of a successful block.
    max_tilt_deg : float, default=10
        Largest tilt of a successful (upright) block.
    supply : int, default=15
        Blocks of each colour in the rack (a grid may use at most that many).
    speed : float, default=0.8
        Travel speed of the gripper, m/s.
    timestep : float, default=0.002
        Physics time step, seconds.
    control_every : int, default=5
        Physics steps between two updates of the gripper target (100 Hz control).
    sleep : bool, default=True
        Let MuJoCo put bodies at rest to sleep (see :func:`scene_xml`).
    """

    def __init__(
        self,
        seed: int | None = 0,
        *,
        noise: NoiseModel | None = None,
        tolerance: float = 0.008,
        max_tilt_deg: float = 10.0,
        supply: int = MAX_PER_COLOUR,
        speed: float = 0.8,
        timestep: float = 0.002,
        control_every: int = 5,
        sleep: bool = True,
    ) -> None:
        self.seed = seed
        self.noise = noise or NoiseModel()
        self.tolerance = tolerance
        self.max_tilt_deg = max_tilt_deg
        self.supply = supply
        self.speed = speed
        self.control_every = control_every
        self.model = mujoco.MjModel.from_xml_string(
            scene_xml(supply, timestep=timestep, sleep=sleep)
        )
        self.data = mujoco.MjData(self.model)
        self._block_body = np.array(
            [self.model.body(f"block_{i}").id for i in range(4 * supply)], dtype=np.int64
        )
        self._block_qadr = np.array(
            [self.model.jnt_qposadr[self.model.body_jntadr[b]] for b in self._block_body]
        )
        self._block_dadr = np.array(
            [self.model.jnt_dofadr[self.model.body_jntadr[b]] for b in self._block_body]
        )
        self._weld = np.array([self.model.equality(f"grip_{i}").id for i in range(4 * supply)])
        self._mgrip = int(self.model.body_mocapid[self.model.body("gripper").id])
        self._mbridge = int(self.model.body_mocapid[self.model.body("bridge").id])
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.steps = 0
        self.reset()

    # -- state ----------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Every block back in the rack, the gripper over the dispenser, the noise reseeded
        (with ``seed`` if given, else the constructor's)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.eq_active[:] = 0
        mujoco.mj_forward(self.model, self.data)
        self.rng = np.random.default_rng(self.seed if seed is None else seed)
        self._free = {k: list(range(k * self.supply, (k + 1) * self.supply)) for k in range(4)}
        self.placed: dict[int, int] = {}  # cell -> block index
        self._results: dict[int, BlockResult] = {}
        self._gpos = np.array(self.data.mocap_pos[self._mgrip], dtype=np.float64)
        self._gyaw = 0.0

    def block_pose(self, i: int) -> tuple[FloatArray, FloatArray]:
        """Position (3,) and rotation matrix (3, 3) of block i."""
        b = self._block_body[i]
        pos: FloatArray = np.array(self.data.xpos[b])
        mat: FloatArray = np.array(self.data.xmat[b]).reshape(3, 3)
        return pos, mat

    def _tilt_deg(self, i: int) -> float:
        zz = float(self.data.xmat[self._block_body[i]][8])
        return float(np.degrees(np.arccos(np.clip(zz, -1.0, 1.0))))

    def _wake(self, i: int) -> None:
        """Wake block i's kinematic tree after moving it by hand (a rack block rests alone,
        so its sleeping island is itself)."""
        tree = self.model.body_treeid[self._block_body[i]]
        if self.data.tree_asleep[tree] >= 0:
            self.data.tree_asleep[tree] = -(mujoco.mjMINAWAKE + 1)

    # -- motion ---------------------------------------------------------------------------------
    def _step(self, n: int) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)
        self.steps += n

    def _set_gripper(self, pos: FloatArray, yaw: float) -> None:
        self.data.mocap_pos[self._mgrip] = pos
        self.data.mocap_quat[self._mgrip] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        self.data.mocap_pos[self._mbridge, 1] = pos[1]  # the bridge follows the gripper along y
        self._gpos = np.array(pos, dtype=np.float64)
        self._gyaw = yaw

    def _move(
        self, goal: Sequence[float], yaw: float | None = None, speed: float | None = None
    ) -> None:
        """Drive the gripper to ``goal`` along a straight line with a smooth (minimum-jerk)
        profile, updating the target every ``control_every`` physics steps."""
        start = self._gpos.copy()
        goal_arr = np.asarray(goal, dtype=np.float64)
        yaw0, yaw1 = self._gyaw, self._gyaw if yaw is None else yaw
        dist = float(np.linalg.norm(goal_arr - start))
        duration = max(dist / (speed or self.speed) * 1.875, 0.02)  # peak speed of min-jerk
        dt = self.model.opt.timestep * self.control_every
        n = max(int(np.ceil(duration / dt)), 1)
        for k in range(1, n + 1):
            s = k / n
            s = s * s * s * (10 - 15 * s + 6 * s * s)
            self._set_gripper(start + (goal_arr - start) * s, yaw0 + (yaw1 - yaw0) * s)
            self._step(self.control_every)

    def _descend(self, i: int, stall: float) -> bool:
        """Lower the held block i to its release height; stop early (and return True) when
        contact holds it back by more than ``stall`` metres.

        The speed depends on the height of the block's bottom face ``h``: slow (3 cm/s)
        while it passes the neighbours' top edges (``h`` within 1 cm below the block
        height, where chamfers meet), 12 cm/s down the neighbours' flat sides, slow again
        for the last centimetre.
        """
        dt = self.model.opt.timestep * self.control_every
        target = self._gpos.copy()
        bottom = target[2] - BLOCK_HEIGHT
        while bottom > _RELEASE_BOTTOM + 1e-9:
            slow = bottom > BLOCK_HEIGHT - 0.010 or bottom < 0.010
            bottom = max(bottom - (0.03 if slow else 0.12) * dt, _RELEASE_BOTTOM)
            target[2] = bottom + BLOCK_HEIGHT
            self._set_gripper(target, self._gyaw)
            self._step(self.control_every)
            lag = (self.data.xpos[self._block_body[i]][2] - _HZ) - bottom
            if lag > stall:
                return True
        return False

    def _settle(self, max_time: float = 0.4, tol: float = 2e-3) -> None:
        """Step until every block is nearly at rest (or ``max_time`` has passed)."""
        n = max(int(0.02 / self.model.opt.timestep), 1)
        t_end = self.data.time + max_time
        while self.data.time < t_end:
            self._step(n)
            if float(np.abs(self.data.qvel).max(initial=0.0)) < tol:
                return

    # -- actions --------------------------------------------------------------------------------
    def place(self, cell: int, colour: int, *, stall: float = 0.0015) -> BlockResult:
        """Pick a block of ``colour`` (1..4) at the dispenser and place it in ``cell`` (0..80).

        Returns the block's result as it stands once it has settled (``final_xy`` is updated
        by :meth:`evaluate` after later placements).
        """
        if not 1 <= colour <= len(COLOURS):
            raise ValueError("colour must be 1 red, 2 yellow, 3 green or 4 blue")
        if not 0 <= cell < SIDE * SIDE:
            raise ValueError("cell must lie in 0..80")
        if cell in self.placed:
            raise ValueError(f"cell {cell} already holds a block")
        if not self._free[colour - 1]:
            raise ValueError(f"no {COLOURS[colour - 1]} block left in the supply")
        t0 = self.data.time
        i = self._free[colour - 1].pop(0)
        fx, fy = _DISPENSER
        travel_z = _TRAVEL_BOTTOM + BLOCK_HEIGHT
        self._move((fx, fy, travel_z), yaw=0.0)
        # the human hand-off: the block appears on the dispenser pad, at rest
        q, v = self._block_qadr[i], self._block_dadr[i]
        self.data.qpos[q : q + 7] = (fx, fy, _HZ + 0.0003, 1.0, 0.0, 0.0, 0.0)
        self.data.qvel[v : v + 6] = 0.0
        self._wake(i)
        mujoco.mj_forward(self.model, self.data)
        self._move((fx, fy, BLOCK_HEIGHT + 0.001), speed=0.4)
        self.data.eq_active[self._weld[i]] = 1
        self._step(10)
        self._move((fx, fy, travel_z), speed=0.4)

        target = np.array(cell_centre(cell))
        err, yaw = self.noise.sample(target, self.rng)
        aim = target + err
        self._move((aim[0], aim[1], travel_z), yaw=yaw)
        self._move((aim[0], aim[1], 2 * BLOCK_HEIGHT + 0.004), speed=0.4)
        stalled = self._descend(i, stall)
        if not stalled:
            self._step(10)
        self.data.eq_active[self._weld[i]] = 0
        self._step(5)
        self._move((aim[0], aim[1], travel_z), speed=0.4)
        self._settle()

        pos, _ = self.block_pose(i)
        result = BlockResult(
            cell=int(cell),
            colour=int(colour),
            target_xy=(float(target[0]), float(target[1])),
            placed_xy=(float(pos[0]), float(pos[1])),
            placement_error=float(np.hypot(*(pos[:2] - target))),
            commanded_error=float(np.hypot(*err)),
            stalled=stalled,
            time=float(self.data.time - t0),
        )
        self.placed[int(cell)] = i
        self._results[int(cell)] = result
        self._update(result, i)
        return result

    def _update(self, result: BlockResult, i: int) -> None:
        pos, _ = self.block_pose(i)
        result.final_xy = (float(pos[0]), float(pos[1]))
        result.displacement = float(
            np.hypot(pos[0] - result.target_xy[0], pos[1] - result.target_xy[1])
        )
        result.tilt_deg = self._tilt_deg(i)
        result.height = float(pos[2])
        on_table = abs(pos[2] - _HZ) < 0.004
        result.upright = bool(result.tilt_deg < self.max_tilt_deg and on_table)
        result.success = bool(result.upright and result.displacement <= self.tolerance)

    def home(self) -> None:
        """Park the gripper over the dispenser (off the grid, out of the cameras' way) and let
        the table come to rest."""
        fx, fy = _DISPENSER
        self._move((fx, fy, _TRAVEL_BOTTOM + BLOCK_HEIGHT), yaw=0.0)
        self._settle()

    def evaluate(self) -> list[BlockResult]:
        """Refresh every placed block's final pose and success; results in placement order."""
        for cell, i in self.placed.items():
            self._update(self._results[cell], i)
        return list(self._results.values())

    def build(self, grid: Sequence[int] | NDArray[Any], *, seed: int | None = None) -> BuildReport:
        """Build a model from scratch (the rack refilled) and report its outcome.

        Parameters
        ----------
        grid : array-like of int, shape (81,) or (9, 9)
            Cell codes (0 empty, 1 red, 2 yellow, 3 green, 4 blue), row-major, row 0 far.
        seed : int, optional
            Noise seed of this build (defaults to the arm's seed).

        Returns
        -------
        BuildReport
        """
        g = _as_grid(grid)
        counts = np.bincount(g, minlength=5)[1:]
        if counts.max() > self.supply:
            raise ValueError(f"this arm's rack holds {self.supply} blocks per colour")
        wall0 = time.perf_counter()
        self.reset(seed)
        for cell in build_order(g):
            self.place(cell, int(g[cell]))
        self.home()
        blocks = self.evaluate()
        disp = np.array([b.displacement for b in blocks], dtype=np.float64)
        built = self.grid_from_state()
        return BuildReport(
            grid=g.tolist(),
            built_grid=built.tolist(),
            blocks=blocks,
            n_blocks=len(blocks),
            n_success=sum(b.success for b in blocks),
            max_displacement=float(disp.max(initial=0.0)),
            mean_displacement=float(disp.mean()) if disp.size else 0.0,
            success=all(b.success for b in blocks),
            grid_matches=bool(np.array_equal(built, g)),
            sim_time=float(self.data.time),
            wall_time=time.perf_counter() - wall0,
            seed=self.seed if seed is None else seed,
            tolerance=self.tolerance,
        )

    # -- perception -----------------------------------------------------------------------------
    def grid_from_state(self) -> IntArray:
        """The model as it stands on the table: (81,) cell codes read from the blocks' poses.

        A block counts in the cell that holds its centre (blocks in the rack or beyond the
        grid are ignored); when two blocks share a cell the one nearer its centre wins.
        """
        grid = np.zeros(SIDE * SIDE, dtype=np.int64)
        best = np.full(SIDE * SIDE, np.inf)
        xy = self.data.xpos[self._block_body, :2]
        c = np.floor((xy[:, 0] + _GRID_HALF) / CELL).astype(np.int64)
        r = np.floor((_GRID_HALF - xy[:, 1]) / CELL).astype(np.int64)
        inside = (c >= 0) & (c < SIDE) & (r >= 0) & (r < SIDE)
        for i in np.flatnonzero(inside):
            cell = int(r[i] * SIDE + c[i])
            cx, cy = cell_centre(cell)
            dist = float(np.hypot(xy[i, 0] - cx, xy[i, 1] - cy))
            if dist < best[cell]:
                best[cell] = dist
                grid[cell] = i // self.supply + 1
        return grid

    def render(
        self, width: int = 320, height: int = 240, camera: str = "overview"
    ) -> NDArray[np.uint8]:
        """An RGB image (height, width, 3) uint8 of the scene from a fixed camera
        (``"overview"``: oblique from the dispenser side; ``"top"``: straight down).

        Needs an OpenGL context (``MUJOCO_GL=egl`` or ``osmesa`` when headless).
        """
        key = (width, height)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(self.model, height, width)
        renderer = self._renderers[key]
        renderer.update_scene(self.data, camera=camera)
        img: NDArray[np.uint8] = renderer.render().copy()
        return img

    def render_png(self, width: int = 480, height: int = 360, camera: str = "overview") -> bytes:
        """:meth:`render` encoded as PNG bytes (what a robot uploads as the built model)."""
        import io

        from PIL import Image  # a project dependency

        buffer = io.BytesIO()
        Image.fromarray(self.render(width, height, camera)).save(buffer, format="PNG")
        return buffer.getvalue()

    def close(self) -> None:
        """Free the renderers' OpenGL contexts."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> BlockArm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def learned_difficulty_experiment(
    n_builds: int = 120, *, seed: int = 0, test_fraction: float = 0.4, n_splits: int = 1
) -> dict[str, Any]:
    """Build ``n_builds`` synthetic crowd demonstrations, then compare the learned
    difficulty with the paper's d on the held-out builds
    (:func:`robots.sim.difficulty.evaluate_outcomes`).

    Returns that comparison (averaged over ``n_splits`` random splits when > 1) plus
    ``builds``, ``wall_time`` and ``mean_blocks``.
    """
    from robots.imitation.synthetic import make_demonstrations
    from robots.sim.difficulty import evaluate_outcomes

    grids, _, _ = make_demonstrations(max(1, -(-n_builds // 9)), random_state=seed)
    per_colour = np.stack([np.bincount(g, minlength=5)[1:] for g in grids]).max(axis=1)
    grids = grids[per_colour <= MAX_PER_COLOUR][:n_builds]
    arm = BlockArm(seed=seed)
    wall0 = time.perf_counter()
    failed = [int(not arm.build(g, seed=seed * 100_003 + k).success) for k, g in enumerate(grids)]
    out = evaluate_outcomes(
        grids, failed, test_fraction=test_fraction, n_splits=n_splits, random_state=seed
    )
    out.pop("test_indices", None)
    out.update(
        builds=len(failed),
        wall_time=time.perf_counter() - wall0,
        mean_blocks=float((grids > 0).sum(axis=1).mean()),
    )
    return out


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m robots.sim.arm [--builds N] [--seed S] [--splits K] [--render out.png]``:
    build N synthetic crowd models, print learned vs hand-set difficulty on held-out builds
    (JSON, metrics averaged over K random splits)."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--builds", type=int, default=120)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--splits", type=int, default=20, help="random train/test splits")
    parser.add_argument("--render", help="also write a PNG of a built 3 x 3 model here")
    args = parser.parse_args(argv)
    report = learned_difficulty_experiment(args.builds, seed=args.seed, n_splits=args.splits)
    report.pop("model")
    report.pop("splits", None)
    print(json.dumps(report, indent=2))
    if args.render:
        from PIL import Image  # a project dependency; only this command needs it

        with BlockArm(seed=args.seed) as arm:
            g = np.zeros((SIDE, SIDE), dtype=np.int64)
            g[3:6, 3:6] = [[1, 2, 1], [3, 4, 3], [1, 2, 1]]
            arm.build(g)
            Image.fromarray(arm.render(640, 480)).save(args.render)


if __name__ == "__main__":
    main()
