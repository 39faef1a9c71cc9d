"""PURE (numpy only): a simulated crowd of block-model demonstrators and raters (seed 000).

Seed 000 collects demonstrations through two web pages: a *build* page (a 9 x 9 grid,
red/yellow/green/blue blocks, at most 15 of each; the header names the class and, when
*fully specified*, the part name of every colour) and a *rate* page (ten models of one
class, each rated 1 (poor) to 5 (excellent)). This module stands in for the people on
both pages so that the goal model, the imitation search and the reproduction of the
paper's figures can run without them. Nothing here is real crowd data.

What is simulated
-----------------
* **Procedural shapes** (:func:`draw_model`). Each class has a drawing rule that places
  its parts with random size, position, proportions, symmetry and style: a car's body
  length and height, cabin (or none), window layout and wheel count and size; a house's
  wall (filled or hollow), roof (peaked, flat, stepped, single slope, hollow), door and
  windows; a person's head, body, arm pose and leg stance; a flower's head style and
  stem; a fish's body, tail and fins; a snake's path (line, zigzag, meander, spiral,
  random walk); a turtle seen from above or from the side; a chick's body, head and legs;
  a tree's crown (round, conifer, cloud, column), trunk and fruit. Models face left or
  right, sit anywhere on the board (or near its centre, by worker habit) and get a
  worker's sloppiness (blocks dropped or added next to a part). Every grid fits the 9 x 9
  board with at most 15 blocks of a colour (:mod:`crowdplatform.core.grid`).
* **Workers** (:class:`WorkerStyle`): each account has habits (size, hollow or filled
  parts, rounded or boxy blobs, facing, centring, sloppiness, leaving out optional parts,
  extra detail, skill) drawn once and kept across its HITs, so demonstrations cluster by
  worker as real crowd data does.
* **Labels as the platform records them** (``hits.kinds.build.clean_answer``): the class
  is always the HIT's class. Fully specified: each used colour carries the HIT's part name
  (the system vocabulary :data:`robots.imitation.synthetic.PARTS`), an unused colour
  ``""``, the title is ``""`` or the class name. Partially specified: the worker types a
  name for every colour used, with synonyms, descriptions, case variants and
  misspellings (:func:`name_part`), and a title that is a variant class name
  (:func:`variant_title`). Free text exists *only* in partial mode.
* **Spam** keeps the HIT's class (the platform stores the HIT's class, whatever was
  built): *scatter* (random blocks), *minimal* (a short line of blocks, "data without
  following the instructions") and *ring* spam: operators with several accounts who
  submit the same grid from different accounts ("repeated data from multiple accounts",
  seed 000 §VI). In fully specified HITs spam uses only colours the HIT names (the
  platform refuses other colours); its part names are the HIT's.
* **Latent quality** per demonstration (completeness, neatness, size, symmetry, worker
  skill; spam far below) and **raters** (:func:`simulate_ratings`) with a taste model:
  rating = cut(quality + rater leniency + rater taste . model traits + noise) into 1..5;
  a share of raters are random clickers.
* **Local demonstrators** (:func:`local_demonstrations`): a few careful people, one model
  per class each, fully specified, no spam (seed 000 §V-B: three local participants, one
  example per class each).
* **The accuracy ceiling** (:func:`accuracy_ceiling`): the best accuracy any predictor
  can reach on these labels, that of the Bayes-optimal predictor which knows what
  generated each grid (an honest demonstration's class and canonical part names; for
  spam only that it is spam and which colours it uses, since a spam grid depends on
  nothing else) but not the noise draws.

Where each parameter comes from
-------------------------------
Every default of :class:`CrowdConfig` and :class:`RaterConfig` says whether it is the
seed's number or assumed. Seed 000 gives: the classes, the 9 x 9 board, 15 blocks per
colour, 100 build HITs per class, ten models per rate HIT rated 1..5, three local
demonstrators with one model per class, that spammers exist (some with repeated data
from multiple accounts) and that partially specified part names vary widely. It gives
no share of spam and no measure of the variation of names: those are assumed (the spam
share is put at the scale of seed 002 Table I, whose *bad* submissions without
qualification tests are 10.24-20.58 % on its drawing tasks).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplatform.core.grid import COLOURS, MAX_PER_COLOUR, N_CELLS, N_COLOURS, SIDE
from robots.imitation.vocabulary import CLASSES, OPTIONAL, PARTS

__all__ = [
    "CLASSES",
    "CLASS_VARIANTS",
    "PARTS",
    "PART_SYNONYMS",
    "SPAM_KINDS",
    "CrowdConfig",
    "CrowdDemonstrations",
    "RaterConfig",
    "Ratings",
    "WorkerStyle",
    "accuracy_ceiling",
    "crowd_demonstrations",
    "distinct_up_to_translation",
    "draw_model",
    "duplicate_share",
    "local_demonstrations",
    "misspell",
    "name_part",
    "normalise_translation",
    "satisfaction",
    "simulate_ratings",
    "variant_title",
]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
StrArray = NDArray[np.str_]

RED, YELLOW, GREEN, BLUE = 1, 2, 3, 4
#: Kinds of spam (``CrowdDemonstrations.spam_kind``; ``""`` for honest work).
SPAM_KINDS = ("scatter", "minimal", "ring")
_CANVAS = 24  # drawing canvas; a model is cropped from it and must fit 9 x 9
_MAX_TRIES = 60

# --------------------------------------------------------------------------- vocabulary

#: What people call a part instead of the system's word (partially specified HITs only).
#: Keys are the canonical names of :data:`PARTS`; ``(class, name)`` keys override for a class.
PART_SYNONYMS: dict[str | tuple[str, str], tuple[str, ...]] = {
    "body": ("torso", "main body", "middle"),
    ("car", "body"): ("chassis", "car body", "frame", "base", "bottom"),
    ("fish", "body"): ("scales", "fish body", "middle"),
    ("chick", "body"): ("feathers", "chick body", "belly", "fluff"),
    ("person", "body"): ("torso", "shirt", "chest", "trunk"),
    "window": ("windows", "glass", "windshield", "windscreen"),
    ("house", "window"): ("windows", "glass", "panes", "light"),
    "wheel": ("wheels", "tires", "tyres", "tire"),
    "head": ("face", "skull", "neck"),
    "legs": ("feet", "leg", "foot", "pants"),
    "arms": ("hands", "arm", "sleeves"),
    "roof": ("rooftop", "top", "attic", "shingles"),
    "door": ("entrance", "front door", "doorway", "gate"),
    "wall": ("walls", "house", "bricks", "siding", "building"),
    "petal": ("petals", "flower", "bloom", "blossom"),
    "center": ("centre", "middle", "pistil", "pollen", "stamen"),
    "stem": ("stalk", "leaf", "leaves", "stem and leaves"),
    "eye": ("eyes", "pupil", "eyeball"),
    "fin": ("fins", "flipper"),
    "tail": ("tail fin", "back fin", "tailfin"),
    "tongue": ("mouth", "fangs", "tounge"),
    "shell": ("back", "carapace", "body", "top shell"),
    ("turtle", "legs"): ("flippers", "feet", "leg", "paws"),
    "beak": ("mouth", "bill", "nose"),
    ("chick", "legs"): ("feet", "claws", "leg", "talons"),
    "fruit": ("apples", "apple", "fruits", "cherries", "berries"),
    "trunk": ("wood", "bark", "stump", "log"),
    "leaves": ("leaf", "branches", "crown", "foliage", "top"),
}

#: Variant class names typed as a model's title in partially specified HITs.
CLASS_VARIANTS: dict[str, tuple[str, ...]] = {
    "car": ("automobile", "race car", "sports car", "vehicle", "auto", "my car", "red car"),
    "person": ("man", "human", "woman", "stick figure", "boy", "girl", "me", "guy"),
    "house": ("home", "cottage", "hut", "building", "my house", "cabin"),
    "flower": ("rose", "tulip", "daisy", "plant", "sunflower", "red flower"),
    "fish": ("goldfish", "nemo", "fishy", "tropical fish", "a fish"),
    "snake": ("serpent", "cobra", "python", "snek", "rattlesnake"),
    "turtle": ("tortoise", "sea turtle", "turtel", "ninja turtle"),
    "chick": ("chicken", "bird", "baby bird", "duckling", "baby chick", "chicky"),
    "tree": ("apple tree", "oak", "pine tree", "fruit tree", "oak tree"),
}

_JUNK = ("a", "asdf", "x", "part", "thing", "ok", "good", "1", "aaa", "idk", "na", "block",
         "blocks", "test", "stuff", "qwe", "nice", "yes", "-", "?")  # fmt: skip
_COLOUR_WORDS = tuple(f"{c} part" for c in COLOURS)
_ADJECTIVES = ("big", "small", "the", "front", "little", "two", "my", "black", "round")
_KEYBOARD = (
    "qwertyuiop",
    "asdfghjkl",
    "zxcvbnm",
)


def _neighbours() -> dict[str, str]:
    where = {ch: (r, c) for r, row in enumerate(_KEYBOARD) for c, ch in enumerate(row)}
    out: dict[str, str] = {}
    for ch, (r, c) in where.items():
        near = [
            k for k, (r2, c2) in where.items() if k != ch and abs(r2 - r) <= 1 and abs(c2 - c) <= 1
        ]
        out[ch] = "".join(sorted(near))
    return out


_NEAR = _neighbours()


def misspell(word: str, rng: np.random.Generator) -> str:
    """One typing slip in ``word``: a letter dropped, doubled, swapped or mistyped.

    The mistyped letter is a keyboard neighbour (QWERTY). Words shorter than three
    letters come back unchanged. The result always differs from ``word`` when it can.
    """
    letters = [i for i, ch in enumerate(word) if ch.isalpha()]
    if len(word) < 3 or not letters:
        return word
    for _ in range(8):
        i = int(rng.choice(letters))
        kind = int(rng.integers(4))
        if kind == 0:
            out = word[:i] + word[i + 1 :]
        elif kind == 1:
            out = word[:i] + word[i] + word[i:]
        elif kind == 2 and i + 1 < len(word):
            out = word[:i] + word[i + 1] + word[i] + word[i + 2 :]
        else:
            near = _NEAR.get(word[i].lower(), "")
            if not near:
                continue
            out = word[:i] + str(rng.choice(list(near))) + word[i + 1 :]
        if out != word and out.strip():
            return out
    return word


def _synonyms(class_name: str, canonical: str) -> tuple[str, ...]:
    return PART_SYNONYMS.get((class_name, canonical)) or PART_SYNONYMS.get(canonical, ())


def _cased(text: str, case: str) -> str:
    if case == "title":
        return text.title()
    if case == "upper":
        return text.upper()
    if case == "capital":
        return text[:1].upper() + text[1:]
    return text


# --------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class WorkerStyle:
    """One account's habits, drawn once and kept across its HITs (all assumed).

    Attributes
    ----------
    size : float in [0, 1]
        Preferred model size (0 smallest sizes of every rule, 1 largest).
    hollow : float
        Probability of drawing a wall, shell or body as an outline.
    roundness : float
        Threshold of the blob rule: lower is rounder (corners cut), higher boxier.
    facing : float
        Probability of facing left (the model mirrored).
    centred : float
        Probability of building near the board's centre rather than anywhere.
    sloppiness : float
        Mean number (Poisson) of blocks dropped from, or added next to, a part.
    omit : float
        Probability of leaving out each optional part (its colour then unused).
    detail : float
        Probability of each optional extra (chimney, leaves on a stem, feet, fins...).
    skill : float
        The worker's share of the latent quality (standard-normal scale).
    canonical : float
        Partial mode: probability of naming a part with the system's word.
    case : str
        Partial mode: how the worker writes names ("lower", "capital", "title", "upper").
    misspell : float
        Partial mode: probability of a typing slip per name.
    title_canonical : float
        Partial mode: probability of titling the model with the class name itself.
    """

    size: float = 0.5
    hollow: float = 0.15
    roundness: float = 1.0
    facing: float = 0.5
    centred: float = 0.5
    sloppiness: float = 0.5
    omit: float = 0.1
    detail: float = 0.3
    skill: float = 0.0
    canonical: float = 0.45
    case: str = "lower"
    misspell: float = 0.08
    title_canonical: float = 0.5


@dataclass(frozen=True)
class CrowdConfig:
    """Parameters of the simulated build-HIT crowd, each with where its value comes from.

    Attributes
    ----------
    n_workers : int, default=150
        Honest accounts. Assumed (seed 000: "hundreds of crowd workers" over its tasks).
    activity : float, default=0.8
        Zipf exponent of how many HITs each honest account takes (a few do many, most do
        few). Assumed.
    spam_share : float, default=0.10
        Share of build HITs answered by spam. Assumed: seed 000 reports spammers without a
        share; seed 002 Table I's bad submissions without qualification are 10.24-20.58 %.
    ring_share : float, default=0.4
        Share of the spam that comes from multi-account rings submitting one grid from
        several accounts (duplicate spam). Assumed (seed 000 §VI names the behaviour).
    ring_accounts : tuple of int, default=(2, 5)
        Accounts per ring, inclusive range. Assumed.
    minimal_share : float, default=0.5
        Share of the other spam that is a short line of blocks (the rest random scatter).
        Assumed.
    n_spam_accounts : int, default=8
        Lone spammer accounts. Assumed.
    sloppiness_max : float, default=2.0
        Worker sloppiness is uniform on [0, sloppiness_max] edits per model. Assumed.
    omit_choices : tuple of float, default=(0.0, 0.1, 0.3)
        A worker's chance to leave out an optional part is one of these. Assumed.
    canonical_mean : float, default=0.45
        Partial mode: mean share of parts named with the system's word (worker shares
        drawn from Beta with this mean). Assumed (seed 000 §VI: "widely varying part
        names provided by the crowd", no figure).
    misspell_mean : float, default=0.08
        Partial mode: mean probability of a typing slip per name. Assumed.
    title_canonical_mean : float, default=0.5
        Partial mode: mean share of titles that are the class name itself. Assumed.
    """

    n_workers: int = 150
    activity: float = 0.8
    spam_share: float = 0.10
    ring_share: float = 0.4
    ring_accounts: tuple[int, int] = (2, 5)
    minimal_share: float = 0.5
    n_spam_accounts: int = 8
    sloppiness_max: float = 2.0
    omit_choices: tuple[float, ...] = (0.0, 0.1, 0.3)
    canonical_mean: float = 0.45
    misspell_mean: float = 0.08
    title_canonical_mean: float = 0.5

    def __post_init__(self) -> None:
        for name in ("spam_share", "ring_share", "minimal_share", "canonical_mean",
                     "misspell_mean", "title_canonical_mean"):  # fmt: skip
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {value}")
        lo, hi = self.ring_accounts
        if not 2 <= lo <= hi:
            raise ValueError("ring_accounts must be (lo, hi) with 2 <= lo <= hi")
        if self.n_workers < 1 or self.n_spam_accounts < 1 or self.sloppiness_max < 0:
            raise ValueError("n_workers, n_spam_accounts >= 1 and sloppiness_max >= 0")


def _beta(rng: np.random.Generator, mean: float, concentration: float = 6.0) -> float:
    if mean <= 0.0 or mean >= 1.0:
        return float(mean)
    return float(rng.beta(mean * concentration, (1.0 - mean) * concentration))


def _draw_worker(rng: np.random.Generator, cfg: CrowdConfig) -> WorkerStyle:
    """A new account's habits. The spreads below are assumed (seed 000 gives none)."""
    return WorkerStyle(
        size=float(rng.beta(2.0, 2.0)),
        hollow=float(rng.choice([0.0, 0.1, 0.4])),
        roundness=float(rng.uniform(0.75, 1.3)),
        facing=float(rng.choice([0.0, 0.5, 1.0])),
        centred=float(rng.choice([0.0, 0.5, 1.0])),
        sloppiness=float(rng.uniform(0.0, cfg.sloppiness_max)),
        omit=float(rng.choice(np.asarray(cfg.omit_choices, dtype=float))),
        detail=float(rng.uniform(0.0, 0.6)),
        skill=float(rng.normal(0.0, 0.5)),
        canonical=_beta(rng, cfg.canonical_mean),
        case=str(rng.choice(["lower", "lower", "lower", "capital", "title", "upper"])),
        misspell=_beta(rng, cfg.misspell_mean, 10.0),
        title_canonical=_beta(rng, cfg.title_canonical_mean),
    )


# --------------------------------------------------------------------------- drawing


class _Pen:
    """Draws one model on a large canvas; rules then crop it to its bounding box."""

    def __init__(self, rng: np.random.Generator, style: WorkerStyle, scale: float) -> None:
        self.rng = rng
        self.style = style
        self.scale = scale
        self.a: IntArray = np.zeros((_CANVAS, _CANVAS), dtype=np.int64)
        self.omitted: set[int] = set()
        self.class_name = ""

    # randomness biased by the worker's habits
    def size(self, lo: int, hi: int) -> int:
        """An integer in ``[lo, hi]``, near the worker's preferred size (times ``scale``)."""
        u = float(np.clip(self.style.size * self.scale + self.rng.normal(0.0, 0.28), 0, 1))
        return lo + int(np.floor(u * (hi - lo + 1 - 1e-9)))

    def coin(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    def pick(self, options: Sequence[str]) -> str:
        return str(options[int(self.rng.integers(len(options)))])

    def between(self, lo: int, hi: int) -> int:
        """Uniform integer in ``[lo, hi]`` (inclusive)."""
        return int(self.rng.integers(lo, hi + 1))

    def keep(self, colour: int) -> bool:
        """Whether an optional part of this colour is drawn (the worker may leave it out)."""
        if colour - 1 in OPTIONAL[self.class_name] and self.coin(self.style.omit):
            self.omitted.add(colour)
            return False
        return True

    def frill(self, weight: float = 1.0) -> bool:
        return self.coin(self.style.detail * weight)

    # primitives (absolute canvas coordinates; later strokes paint over earlier ones)
    def cell(self, r: int, c: int, colour: int) -> None:
        if 0 <= r < _CANVAS and 0 <= c < _CANVAS:
            self.a[r, c] = colour

    def mask(self, m: BoolArray, top: int, left: int, colour: int) -> None:
        h, w = m.shape
        view = self.a[top : top + h, left : left + w]
        view[m[: view.shape[0], : view.shape[1]]] = colour

    def rect(self, top: int, left: int, h: int, w: int, colour: int, hollow: bool = False) -> None:
        m = np.ones((max(h, 0), max(w, 0)), dtype=bool)
        if hollow:
            m = _outline(m)
        self.mask(m, top, left, colour)

    def blob(self, top: int, left: int, h: int, w: int, colour: int, hollow: bool = False) -> None:
        m = _ellipse(h, w, self.style.roundness + float(self.rng.normal(0.0, 0.08)))
        if hollow:
            m = _outline(m)
        self.mask(m, top, left, colour)

    def path(self, cells: Sequence[tuple[int, int]], colour: int) -> None:
        for r, c in cells:
            self.cell(r, c, colour)

    def cells_of(self, colour: int) -> list[tuple[int, int]]:
        rr, cc = np.nonzero(self.a == colour)
        return list(zip(rr.tolist(), cc.tolist(), strict=True))


def _ellipse(h: int, w: int, threshold: float) -> BoolArray:
    """Cells of an ``h`` x ``w`` box inside the inscribed ellipse (``threshold`` ~ 1)."""
    r = (np.arange(h) + 0.5 - h / 2) / (h / 2)
    c = (np.arange(w) + 0.5 - w / 2) / (w / 2)
    m: BoolArray = r[:, None] ** 2 + c[None, :] ** 2 <= threshold
    if h and w and not m.any():
        m[h // 2, w // 2] = True
    # keep the full extent: the middle row and column always reach the box edges
    if h and w:
        m[h // 2, :] = True
        m[:, w // 2] = True
    return m


def _outline(m: BoolArray) -> BoolArray:
    inner = m.copy()
    inner[1:, :] &= m[:-1, :]
    inner[:-1, :] &= m[1:, :]
    inner[:, 1:] &= m[:, :-1]
    inner[:, :-1] &= m[:, 1:]
    inner[0, :] = inner[-1, :] = False
    inner[:, 0] = inner[:, -1] = False
    out: BoolArray = m & ~inner
    return out


X0 = 8  # where rules start drawing on the canvas (room on every side)


def _car(p: _Pen) -> None:
    length = p.size(5, 9)
    bh = p.size(1, 2)
    top = X0 + 3
    p.rect(top, X0, bh, length, RED, hollow=bh == 2 and length >= 6 and p.coin(p.style.hollow))
    if bh == 2:
        body = p.pick(("box", "box", "rounded", "hood", "wedge"))
        if body == "rounded":
            p.a[top + 1, [X0, X0 + length - 1]] = 0
        elif body == "hood":  # a lower bonnet at the front
            p.a[top, X0 + length - p.between(1, 2) : X0 + length] = 0
        elif body == "wedge":
            p.a[top, X0 + length - 1] = 0
            p.a[top, X0] = 0 if p.coin(0.5) else RED
    windows = p.keep(YELLOW)
    if length >= 4 and p.coin(0.85):
        cl = p.between(2, max(2, length - 2))
        ch = 1 if length < 6 else p.between(1, 2)
        where = p.pick(("centre", "centre", "front", "back"))
        off = {"centre": (length - cl) // 2, "front": length - cl - p.between(0, 1),
               "back": p.between(0, 1)}[where]  # fmt: skip
        off = int(np.clip(off, 0, length - cl))
        for i in range(ch):
            shrink = i if (ch == 2 and cl >= 4 and p.coin(0.5)) else 0
            row = top - ch + i
            p.rect(row, X0 + off + (1 - i) * shrink, 1, cl - 2 * (1 - i) * shrink, RED)
        if windows:
            cab = [(r, c) for r, c in p.cells_of(RED) if r < top]
            style = p.pick(("all", "inner", "alternate", "some"))
            chosen: list[tuple[int, int]]
            if style == "all":
                chosen = cab
            elif style == "inner":
                cols = [c for _, c in cab]
                chosen = [(r, c) for r, c in cab if min(cols) < c < max(cols)] or cab[:1]
            elif style == "alternate":
                chosen = [(r, c) for r, c in cab if (c - X0) % 2 == off % 2] or cab[:1]
            else:
                k = p.between(1, max(1, len(cab) - 1))
                idx = p.rng.choice(len(cab), size=k, replace=False)
                chosen = [cab[int(i)] for i in idx]
            p.path(chosen, YELLOW)
    elif windows:
        row = top if bh == 2 else top - 1
        for c in sorted({p.between(1, length - 2) for _ in range(p.between(1, 2))}):
            p.cell(row, X0 + c, YELLOW)
    n_wheels = 3 if length >= 8 and p.coin(0.3) else 2
    ww = 2 if length >= 7 and p.coin(0.4) else 1
    wh = 2 if ww == 2 and p.coin(0.3) else 1
    inset = p.between(0, 1) if length >= 5 else 0
    row = top + bh - (1 if wh == 2 or p.coin(0.15) else 0)
    cols = [inset, length - inset - ww]
    if n_wheels == 3:
        cols.append((length - ww) // 2)
    for c in cols:
        p.rect(row, X0 + c, wh, ww, BLUE)
    if p.frill(0.5):  # spoiler at the back
        p.cell(top - 1 - (1 if p.coin(0.3) else 0), X0, RED)
    if p.frill(0.4):  # bumper at the front
        p.cell(top + bh - 1, X0 + length, RED)


def _person(p: _Pen) -> None:
    hs = p.size(1, 3)
    bw = p.size(1, 3)
    bh = p.size(2, 4)
    top = X0 + hs + (1 if p.coin(0.12) else 0)  # body top row (a gap: a floating head)
    left = X0 + 2
    p.rect(top, left, bh, bw, RED, hollow=bw == 3 and bh >= 3 and p.coin(p.style.hollow))
    if p.frill(0.5):  # dress / coat: the last row wider
        p.rect(top + bh - 1, left - 1, 1, bw + 2, RED)
    head_left = left + (bw - hs) // 2 + (p.between(0, 1) if (bw - hs) % 2 else 0)
    if hs == 3 and p.coin(0.5):  # a round head
        p.mask(np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool), X0, head_left, YELLOW)
    else:
        p.rect(X0 + (3 - hs if hs < 3 and p.coin(0.3) else 0), head_left, hs, hs, YELLOW)
    if p.keep(BLUE):
        pose = p.pick(("down", "out", "up", "diagonal", "wave", "akimbo", "out"))
        la = p.size(1, 3)
        rows = range(top, top + la)
        arms: list[tuple[int, int]] = []
        for side, col in ((-1, left - 1), (1, left + bw)):
            this = pose if pose != "wave" else ("up" if side == 1 else "down")
            if this == "down":
                arms += [(r, col) for r in rows]
            elif this == "out":
                arms += [(top, col + side * i) for i in range(la)]
            elif this == "up":
                arms += [(top, col)] + [(top - i, col + side) for i in range(1, la)]
            elif this == "diagonal":
                arms += [(top + i, col + side * i) for i in range(la)]
            else:  # akimbo
                arms += [(top, col), (top + 1, col + side), (top + 2, col)]
        p.path(arms, BLUE)
    ll = p.size(1, 3)
    stance = p.pick(("straight", "straight", "spread", "feet", "together"))
    bottom = top + bh
    if stance == "together" or bw == 1:
        cols = (
            [left + bw // 2] if stance == "together" else [left - 1 + bw // 2, left + 1 + bw // 2]
        )
    else:
        cols = [left, left + bw - 1]
    legs: list[tuple[int, int]] = []
    for j, col in enumerate(cols):
        side = -1 if j == 0 else 1
        for i in range(ll):
            shift = side * i if stance == "spread" and len(cols) == 2 else 0
            legs.append((bottom + i, col + shift))
        if stance == "feet":
            legs.append((bottom + ll - 1, col + side))
    p.path(legs, GREEN)


def _house(p: _Pen) -> None:
    w = p.size(4, 8)
    h = p.size(2, 5)
    roof_style = p.pick(("peak", "peak", "flat", "trapezoid", "shed", "steps", "hollow peak"))
    wall_top = X0 + 5
    hollow = w * h > MAX_PER_COLOUR or p.coin(p.style.hollow)
    p.rect(wall_top, X0, h, w, BLUE, hollow=hollow)
    over = p.between(0, 1)
    base = w + 2 * over
    roof: list[tuple[int, int]] = []
    if roof_style in ("peak", "hollow peak"):
        steep = p.coin(0.3)
        width, row, left = base, wall_top - 1, X0 - over
        while width > 0:
            for c in range(left, left + width):
                edge = c in (left, left + width - 1)
                if roof_style == "peak" or edge or width <= 2:
                    roof.append((row, c))
            row -= 1
            if steep and width > 2:
                for c in (left, left + width - 1):
                    roof.append((row, c))
                row -= 1
            left += 1
            width -= 2
    elif roof_style == "flat":
        roof = [(wall_top - 1, c) for c in range(X0 - over, X0 - over + base)]
    elif roof_style == "trapezoid":
        roof = [(wall_top - 1, c) for c in range(X0 - over, X0 - over + base)]
        roof += [(wall_top - 2, c) for c in range(X0 - over + 1, X0 - over + base - 1)]
    elif roof_style == "shed":
        for i in range(min(3, base)):
            roof += [(wall_top - 1 - i, c) for c in range(X0 - over + i, X0 - over + base)]
    else:  # steps
        for i, c in enumerate(range(X0 - over, X0 - over + base)):
            height = 1 + min(i, base - 1 - i) // 2
            roof += [(wall_top - 1 - k, c) for k in range(height)]
    p.path(roof, RED)
    if p.frill(0.6):  # chimney
        col = X0 + w - 2 if p.coin(0.5) else X0 + 1
        above = [r for r, c in roof if c == col]
        r0 = min(above) if above else wall_top - 1
        p.path([(r0 - 1, col)] + ([(r0 - 2, col)] if p.coin(0.5) else []), RED)
    dw = 2 if w >= 6 and p.coin(0.3) else 1
    dh = min(h - (0 if hollow else 1), p.between(1, 2)) or 1
    centred_door = p.coin(0.5)
    dc = (w - dw) // 2 if centred_door else p.between(int(w > dw + 1), max(0, w - dw - 1))
    door_cols = range(X0 + dc, X0 + dc + dw)
    p.rect(wall_top + h - dh, X0 + dc, dh, dw, GREEN)
    if p.keep(YELLOW):
        n = p.between(1, 4)
        symmetric = p.coin(0.5)
        free = [
            (r, c)
            for r in range(wall_top, wall_top + h - 1 if h > 2 else wall_top + h)
            for c in range(X0, X0 + w)
            if c not in door_cols and (not hollow or r > wall_top or h <= 2)
        ]
        if not free:
            free = [(wall_top, X0)]
        picks = [
            free[int(i)] for i in p.rng.choice(len(free), size=min(n, len(free)), replace=False)
        ]
        if symmetric:
            picks += [(r, 2 * X0 + w - 1 - c) for r, c in picks]
        big = w >= 7 and h >= 4 and p.coin(0.25)
        for r, c in picks:
            if big:
                p.rect(r, c, 2, 2, YELLOW)
            else:
                p.cell(r, c, YELLOW)
        p.a[wall_top + h - dh : wall_top + h, X0 + dc : X0 + dc + dw] = GREEN


def _flower(p: _Pen) -> None:
    style = p.pick(("plus", "ring", "daisy", "big", "tulip", "x", "ring", "bell"))
    centre = p.keep(YELLOW)
    cr, cc = X0 + 2, X0 + 2
    petals: list[tuple[int, int]] = []
    core: list[tuple[int, int]] = [(cr, cc)]
    if style == "plus":
        petals = [(cr - 1, cc), (cr + 1, cc), (cr, cc - 1), (cr, cc + 1)]
    elif style == "ring":
        petals = [(cr + i, cc + j) for i in (-1, 0, 1) for j in (-1, 0, 1) if i or j]
    elif style == "daisy":
        petals = [(cr + s * d, cc) for s in (-1, 1) for d in (1, 2)]
        petals += [(cr, cc + s * d) for s in (-1, 1) for d in (1, 2)]
    elif style == "x":
        petals = [(cr + i, cc + j) for i in (-1, 1) for j in (-1, 1)]
        if p.coin(0.5):
            petals += [(cr + 2 * i, cc + 2 * j) for i in (-1, 1) for j in (-1, 1)]
    elif style == "bell":  # hanging petals
        petals = [(cr + 1, cc - 1), (cr + 1, cc), (cr + 1, cc + 1), (cr, cc - 1), (cr, cc + 1)]
        petals += [(cr + 2, cc - 1), (cr + 2, cc + 1)] if p.coin(0.5) else [(cr + 2, cc)]
        core = [(cr - 1, cc)] if p.coin(0.5) else [(cr, cc)]
        petals = [x for x in petals if x not in core]
    elif style == "tulip":
        petals = [(cr, cc - 1), (cr, cc + 1), (cr + 1, cc), (cr - 1, cc - 1), (cr - 1, cc + 1)]
        if p.coin(0.5):
            petals += [(cr + 1, cc - 1), (cr + 1, cc + 1)]
    else:  # big: 2 x 2 centre, petals around
        core = [(cr, cc), (cr, cc + 1), (cr + 1, cc), (cr + 1, cc + 1)]
        ring = [(cr + i, cc + j) for i in range(-1, 3) for j in range(-1, 3)]
        corners = {(cr - 1, cc - 1), (cr - 1, cc + 2), (cr + 2, cc - 1), (cr + 2, cc + 2)}
        petals = [x for x in ring if x not in core and (x not in corners or p.coin(0.3))]
    if len(petals) > 4 and p.coin(0.3):  # an irregular head: a petal left out
        petals.pop(p.between(0, len(petals) - 1))
    if p.frill(0.5):  # a longer petal
        r, c = petals[p.between(0, len(petals) - 1)]
        petals.append((r + int(np.sign(r - cr)), c + int(np.sign(c - cc))))
    p.path(petals, RED)
    p.path(core, YELLOW if centre else (RED if p.coin(0.5) else 0))
    bottom = max(r for r, _ in petals + core)
    col = cc + (1 if style == "big" and p.coin(0.5) else 0)
    ls = p.size(2, 5)
    stem: list[tuple[int, int]] = []
    kink = p.between(1, ls) if ls >= 3 and p.coin(0.3) else (0 if p.coin(0.15) else -1)
    for i in range(ls):
        if i == kink:
            col += 1 if p.coin(0.5) else -1
            stem.append((bottom + i, col))
        stem.append((bottom + 1 + i, col))
    leaves = p.between(0, 2) if ls >= 2 else 0
    for j in range(leaves):
        r, c = stem[p.between(0, len(stem) - 1)]
        side = 1 if j == 0 and p.coin(0.5) or j == 1 else -1
        leaf = [(r, c + side)] + ([(r - 1, c + 2 * side)] if p.frill() else [])
        stem += leaf
    if p.frill(0.3):  # grass at the foot
        r, c = stem[-1] if not leaves else max(stem)
        stem += [(r, c - 1), (r, c + 1)]
    p.path(stem, GREEN)
    if p.frill(0.25):  # a bud: a second, smaller flower on a short stem
        r0 = bottom + 1
        c0 = cc + 3 + (1 if style in ("daisy", "x") else 0)
        p.cell(r0, c0, RED)
        p.path([(r0 + 1 + i, c0) for i in range(max(1, ls - 1))], GREEN)


def _fish(p: _Pen) -> None:
    bl = p.size(3, 7)
    bh = p.size(1, 4) if bl >= 4 else p.between(1, 2)
    shape = p.pick(("blob", "blob", "diamond", "rect"))
    top, left = X0 + 2, X0 + 3
    if shape == "diamond" and bh >= 3:
        mid = (bh - 1) / 2
        m = np.array(
            [[abs(r - mid) / (mid + 0.5) + abs(c - (bl - 1) / 2) / ((bl - 1) / 2 + 0.5) <= 1.0
              for c in range(bl)] for r in range(bh)], dtype=bool)  # fmt: skip
        p.mask(m, top, left, RED)
    elif shape == "rect":
        p.rect(top, left, bh, bl, RED, hollow=bh >= 3 and p.coin(p.style.hollow))
        if bh >= 3:
            for r in (top, top + bh - 1):
                p.a[r, left + bl - 1] = 0
    else:
        p.blob(top, left, bh, bl, RED, hollow=bh >= 3 and bl >= 5 and p.coin(p.style.hollow))
    body = p.cells_of(RED)
    rows = sorted({r for r, _ in body})
    mid_row = rows[len(rows) // 2]
    if p.keep(YELLOW):
        eye_row = rows[max(0, (len(rows) - 1) // 3)] if len(rows) >= 3 else rows[0]
        front = max(c for r, c in body if r == eye_row)
        eye_col = front - (1 if bl >= 5 and p.coin(0.7) else 0)
        if len(rows) == 1:
            eye_col = front
        p.cell(eye_row, eye_col, YELLOW)
    back = min(c for _, c in body)
    tail_style = p.pick(("fan", "fork", "bar", "fan", "stub"))
    th = 1 if bh <= 2 else 3
    tail: list[tuple[int, int]] = []
    if tail_style == "fan":
        tail = [(mid_row + i, back - 1) for i in range(-(th // 2), th // 2 + 1)]
        tail += [(mid_row + i, back - 2) for i in range(-(th // 2) - 1, th // 2 + 2)]
    elif tail_style == "fork":
        tail = [(mid_row, back - 1), (mid_row - 1, back - 2), (mid_row + 1, back - 2)]
        if p.coin(0.5):
            tail += [(mid_row - 2, back - 3), (mid_row + 2, back - 3)]
    elif tail_style == "bar":
        tail = [(mid_row + i, back - 1) for i in range(-(th // 2) - 1, th // 2 + 2)]
    else:
        tail = [(mid_row, back - 1), (mid_row, back - 2)]
    p.path(tail, BLUE)
    if p.keep(GREEN):
        cols = sorted({c for _, c in body})
        mid_col = cols[len(cols) // 2] - (1 if len(cols) >= 4 and p.coin(0.5) else 0)
        fins: list[tuple[int, int]] = []
        where = p.pick(("top", "both", "bottom", "top", "side"))
        if where in ("top", "both"):
            r = min(r for r, c in body if c == mid_col) - 1
            fins += [(r, mid_col)] + ([(r, mid_col - 1)] if bl >= 5 and p.coin(0.5) else [])
            if p.frill():
                fins.append((r - 1, mid_col - 1))
        if where in ("bottom", "both"):
            r = max(r for r, c in body if c == mid_col) + 1
            fins += [(r, mid_col)] + ([(r, mid_col - 1)] if p.frill() else [])
        if where == "side":
            fins += [(mid_row + (1 if bh >= 3 else 0), mid_col), (mid_row, mid_col - 1)]
        p.path(fins, GREEN)


def _snake_path(p: _Pen, length: int) -> list[tuple[int, int]]:
    style = p.pick(("line", "zigzag", "meander", "spiral", "walk", "walk", "wave"))
    r, c = X0 + 4, X0
    cells = [(r, c)]
    if style == "line":
        cells = [(r, c + i) for i in range(min(length, 9))]
    elif style in ("zigzag", "wave"):
        seg = p.between(2, 4)
        step = p.between(1, 2) if style == "zigzag" else 1
        direction = -1
        while len(cells) < length:
            for _ in range(seg - 1):
                c += 1
                cells.append((r, c))
            for _ in range(step):
                r += direction
                cells.append((r, c))
            direction = -direction
            if style == "wave":
                step = p.between(1, 2)
    elif style == "meander":
        seg = p.between(3, 6)
        heading = 1
        while len(cells) < length:
            for _ in range(seg - 1):
                c += heading
                cells.append((r, c))
            for _ in range(2):
                r += 1
                cells.append((r, c))
            heading = -heading
    elif style == "spiral":
        side = p.between(3, 5)
        moves = [(0, 1), (1, 0), (0, -1), (-1, 0)]
        k, run = 0, side
        while len(cells) < length and run > 0:
            for _ in range(run - 1):
                r, c = r + moves[k % 4][0], c + moves[k % 4][1]
                cells.append((r, c))
            k += 1
            if k % 2 == 0:
                run -= 2
    else:  # random walk with momentum, self-avoiding
        move = (0, 1)
        for _ in range(200):
            if len(cells) >= length:
                break
            if p.coin(0.35):  # turn left or right
                move = (move[1], move[0]) if p.coin(0.5) else (-move[1], -move[0])
            nxt = (cells[-1][0] + move[0], cells[-1][1] + move[1])
            clear = all(abs(nxt[0] - a) + abs(nxt[1] - b) > 1 for a, b in cells[:-1])
            if nxt not in cells and clear:
                cells.append(nxt)
    return cells[:length]


def _snake(p: _Pen) -> None:
    length = p.size(5, 14)
    body = _snake_path(p, length)
    if len(body) < 2:
        body = [(X0, X0), (X0, X0 + 1)]
    p.path(body, GREEN)
    (hr, hc), (pr, pc) = body[-1], body[-2]
    dr, dc = hr - pr, hc - pc
    eye = p.pick(("end", "end", "side"))
    if eye == "end":
        er, ec = hr + dr, hc + dc
    else:
        er, ec = hr + dc, hc + dr  # beside the head
        if p.coin(0.5) and len(body) >= 3:
            p.cell(hr - dc, hc - dr, GREEN)  # a wider head
    p.cell(er, ec, YELLOW)
    tip_r, tip_c = (er, ec) if eye == "end" else (hr, hc)
    if p.keep(RED):
        if p.coin(0.6):
            p.path(
                [(tip_r + dr * (i + 1), tip_c + dc * (i + 1)) for i in range(p.between(1, 2))], RED
            )
        else:  # forked
            fr, fc = tip_r + dr, tip_c + dc
            p.path([(fr, fc), (fr + dr + dc, fc + dc + dr), (fr + dr - dc, fc + dc - dr)], RED)
    if p.frill(0.3):  # a pointed tail
        (tr, tc), (nr, nc) = body[0], body[1]
        p.cell(tr + (tr - nr), tc + (tc - nc), GREEN)


def _turtle(p: _Pen) -> None:
    if p.coin(0.6):  # seen from above
        h = p.size(3, 5)
        w = p.size(3, 5)
        shape = p.pick(("blob", "rect", "blob", "diamond"))
        hollow = h >= 4 and w >= 4 and p.coin(p.style.hollow)
        if shape == "rect":
            p.rect(X0, X0, h, w, GREEN, hollow=hollow)
        elif shape == "diamond" and h >= 3 and w >= 3:
            mr, mc = (h - 1) / 2, (w - 1) / 2
            m = np.array([[abs(r - mr) / (mr + 0.6) + abs(c - mc) / (mc + 0.6) <= 1.0
                           for c in range(w)] for r in range(h)], dtype=bool)  # fmt: skip
            p.mask(m, X0, X0, GREEN)
        else:
            p.blob(X0, X0, h, w, GREEN, hollow=hollow)
        heading = p.pick(("right", "up", "right", "left", "down"))
        mid_r, mid_c = X0 + (h - 1) // 2, X0 + (w - 1) // 2
        neck = p.between(1, 2)
        head: list[tuple[int, int]] = []
        if heading == "right":
            head = [(mid_r, X0 + w + i) for i in range(neck)]
        elif heading == "left":
            head = [(mid_r, X0 - 1 - i) for i in range(neck)]
        elif heading == "up":
            head = [(X0 - 1 - i, mid_c) for i in range(neck)]
        else:
            head = [(X0 + h + i, mid_c) for i in range(neck)]
        if p.frill(0.5):  # a wider head
            r, c = head[-1]
            head.append((r, c + 1) if heading in ("up", "down") else (r + 1, c))
        p.path(head, YELLOW)
        attach = p.pick(("corner", "side", "corner"))
        legs: list[tuple[int, int]] = []
        corners = [(-1, -1), (-1, 1), (1, -1), (1, 1)]
        if p.coin(0.15):  # two legs only: front pair, back pair or a diagonal
            corners = [corners[i] for i in ((0, 1), (2, 3), (0, 3))[p.between(0, 2)]]
        for sr, sc in corners:
            r = X0 - 1 if sr < 0 else X0 + h
            c = X0 - 1 if sc < 0 else X0 + w
            if attach == "side":
                r = X0 if sr < 0 else X0 + h - 1
            legs.append((r, c))
            if p.frill(0.4):
                legs.append((r + sr, c + sc))
        p.path(legs, BLUE)
        if p.frill(0.6):  # tail, opposite the head
            back = {"right": (mid_r, X0 - 1), "left": (mid_r, X0 + w), "up": (X0 + h, mid_c),
                    "down": (X0 - 1, mid_c)}[heading]  # fmt: skip
            p.cell(*back, GREEN)
    else:  # side view: a dome on legs
        w = p.size(4, 7)
        h = p.size(2, 3)
        m = _ellipse(2 * h, w, p.style.roundness)[:h]
        if p.coin(p.style.hollow):
            m = _outline(m)
            m[-1, :] = True
        p.mask(m, X0, X0, GREEN)
        base = X0 + h
        n_legs = p.between(2, 4) if w >= 5 else 2
        spots = np.linspace(0, w - 1, n_legs).round().astype(int)
        ll = p.between(1, 2)
        p.path([(base + i, X0 + int(s)) for s in spots for i in range(ll)], BLUE)
        neck = p.between(0, 2)
        p.path(
            [(base - 1 - i, X0 + w + i) for i in range(neck)] + [(base - 1 - neck, X0 + w + neck)],
            YELLOW,
        )
        if p.frill(0.5):
            p.cell(base - 1, X0 - 1, GREEN)


def _chick(p: _Pen) -> None:
    style = p.pick(("two", "two", "egg", "snowman"))
    bw = p.size(3, 5)
    bh = p.size(2, 4)
    body_top = X0 + 3
    p.blob(body_top, X0, bh, bw, YELLOW, hollow=bh >= 3 and bw >= 5 and p.coin(p.style.hollow))
    if style == "egg":
        hr, hc_front = body_top + (1 if bh >= 3 else 0), X0 + bw - 1
    else:
        hs = p.between(1, 3) if style == "two" else p.between(1, 2)
        ahead = int(p.coin(0.4))  # the head juts out in front of the body
        hl = X0 + bw - hs + ahead if style == "two" else X0 + (bw - hs) // 2
        ht = body_top - hs + (1 if p.coin(0.3) and hs > 1 else 0)
        if hs == 3 and p.coin(0.5):
            p.mask(np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool), ht, hl, YELLOW)
        else:
            p.rect(ht, hl, hs, hs, YELLOW)
        hr, hc_front = ht + (hs - 1) // 2, hl + hs - 1
        if p.frill(0.3):  # a crest
            p.cell(ht - 1, hl + hs // 2, YELLOW)
    beak = [(hr, hc_front + 1)]
    if p.coin(0.4):
        beak.append((hr, hc_front + 2) if p.coin(0.5) else (hr + 1, hc_front + 1))
    p.path(beak, RED)
    if p.frill(0.5):  # tail feathers
        p.cell(body_top, X0 - 1, YELLOW)
    if p.keep(BLUE):
        ll = p.between(1, 2)
        n = 2 if bw >= 3 and p.coin(0.8) else 1
        bottom = max(r for r, _ in p.cells_of(YELLOW)) + 1
        cols = [X0 + bw // 2] if n == 1 else [X0 + 1, X0 + bw - 2]
        legs = [(bottom + i, c) for c in cols for i in range(ll)]
        if p.frill(0.6):  # feet, pointing forward
            legs += [(bottom + ll - 1, c + 1) for c in cols]
        p.path(legs, BLUE)


def _tree(p: _Pen) -> None:
    style = p.pick(("round", "round", "conifer", "cloud", "column", "tiers"))
    crown: list[tuple[int, int]] = []
    if style == "round":
        h, w = p.size(3, 5), p.size(3, 5)
        p.blob(X0, X0, h, w, GREEN, hollow=h >= 4 and w >= 4 and p.coin(p.style.hollow))
    elif style == "column":
        h, w = p.size(4, 6), p.between(2, 3)
        p.blob(X0, X0 + 1, h, w, GREEN)
    elif style == "cloud":
        for _ in range(p.between(2, 3)):
            s = p.between(2, 3)
            p.blob(X0 + p.between(0, 1), X0 + p.between(0, 3), s, s, GREEN)
    elif style == "conifer":
        rows = p.size(3, 4)
        for i in range(rows):
            crown += [(X0 + i, X0 + 3 + j) for j in range(-i, i + 1) if i < 3 or abs(j) < 3]
        p.path(crown, GREEN)
    else:  # tiers: stacked small triangles
        for t in range(p.between(2, 3)):
            crown += [(X0 + 2 * t, X0 + 3)] + [(X0 + 2 * t + 1, X0 + 3 + j) for j in (-1, 0, 1)]
            if t and p.coin(0.5):
                crown += [(X0 + 2 * t + 1, X0 + 1), (X0 + 2 * t + 1, X0 + 5)]
        p.path(crown, GREEN)
    leaves = p.cells_of(GREEN)
    if len(leaves) > MAX_PER_COLOUR:
        return  # too big: the caller draws again, smaller
    bottom = max(r for r, _ in leaves)
    cols = sorted(c for r, c in leaves if r == bottom)
    tc = cols[len(cols) // 2]
    tw = 2 if len(cols) >= 4 and p.coin(0.4) else 1
    if tw == 2 and tc + 1 not in cols:
        tc -= 1
    th = p.size(1, 4)
    p.rect(bottom + 1, tc, th, tw, YELLOW)
    if p.frill(0.4):  # roots
        p.path([(bottom + th, tc - 1), (bottom + th, tc + tw)], YELLOW)
    if p.frill(0.25) and th >= 2:  # a branch
        p.cell(bottom + 1, tc + tw, YELLOW)
    if p.keep(RED):
        n = p.between(1, 5)
        if p.coin(0.7):  # fruit in the crown
            picks = p.rng.choice(len(leaves), size=min(n, len(leaves) - 1), replace=False)
            p.path([leaves[int(i)] for i in picks], RED)
        else:  # fruit hanging under the crown or fallen on the ground
            spots = [
                (bottom + 1, c)
                for c in cols
                if abs(c - tc) > 1 or tw == 2 and c not in (tc, tc + 1)
            ]
            spots = [s for s in spots if s[1] not in range(tc, tc + tw)] or [
                (bottom + th, tc + tw + 1)
            ]
            picks = p.rng.choice(len(spots), size=min(n, len(spots)), replace=False)
            p.path([spots[int(i)] for i in picks], RED)


_RULES: dict[str, Callable[[_Pen], None]] = {
    "car": _car,
    "person": _person,
    "house": _house,
    "flower": _flower,
    "fish": _fish,
    "snake": _snake,
    "turtle": _turtle,
    "chick": _chick,
    "tree": _tree,
}
#: Classes whose models may be turned by quarter turns (seen from above).
_ROTATES = ("snake",)


def _required(class_name: str) -> list[int]:
    return [
        k + 1 for k, name in enumerate(PARTS[class_name]) if name and k not in OPTIONAL[class_name]
    ]


@dataclass(frozen=True)
class _Drawn:
    shape: IntArray  # cropped (h, w)
    omitted: frozenset[int]
    symmetric: bool


def _draw_shape(class_name: str, rng: np.random.Generator, style: WorkerStyle) -> _Drawn:
    rule = _RULES[class_name]
    allowed = {k + 1 for k, name in enumerate(PARTS[class_name]) if name}
    need = _required(class_name)
    for attempt in range(_MAX_TRIES):
        pen = _Pen(rng, style, scale=max(0.0, 1.0 - attempt / 12))
        pen.class_name = class_name
        rule(pen)
        a = pen.a
        if not a.any():
            continue
        rows = np.flatnonzero(a.any(axis=1))
        cols = np.flatnonzero(a.any(axis=0))
        shape = a[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
        counts = np.bincount(shape.ravel(), minlength=N_COLOURS + 1)[1:]
        present = {k + 1 for k in range(N_COLOURS) if counts[k]}
        if (
            shape.shape[0] > SIDE
            or shape.shape[1] > SIDE
            or counts.max() > MAX_PER_COLOUR
            or not present <= allowed
            or any(k not in present for k in need)
        ):
            continue
        if class_name in _ROTATES:
            shape = np.rot90(shape, int(rng.integers(4)))
        if rng.random() < style.facing:
            shape = shape[:, ::-1]
        omitted = frozenset(pen.omitted - present)
        symmetric = bool(np.array_equal(shape, shape[:, ::-1]))
        return _Drawn(np.ascontiguousarray(shape, dtype=np.int64), omitted, symmetric)
    raise RuntimeError(f"could not draw a {class_name} in {_MAX_TRIES} tries")  # pragma: no cover


def _place(shape: IntArray, rng: np.random.Generator, centred: bool) -> IntArray:
    h, w = shape.shape
    grid: IntArray = np.zeros((SIDE, SIDE), dtype=np.int64)
    if centred:
        top = int(np.clip((SIDE - h) // 2 + rng.integers(-1, 2), 0, SIDE - h))
        left = int(np.clip((SIDE - w) // 2 + rng.integers(-1, 2), 0, SIDE - w))
    else:
        top, left = int(rng.integers(0, SIDE - h + 1)), int(rng.integers(0, SIDE - w + 1))
    grid[top : top + h, left : left + w] = shape
    return grid


def _jitter(grid: IntArray, colour: int, rng: np.random.Generator) -> bool:
    """Drop one block of ``colour`` or add one next to it (in place); whether it changed."""
    mine = grid == colour
    count = int(mine.sum())
    if count > 1 and (count >= MAX_PER_COLOUR or rng.random() < 0.5):
        grid.flat[int(rng.choice(np.flatnonzero(mine)))] = 0
        return True
    if count >= MAX_PER_COLOUR:
        return False
    near = np.zeros_like(mine)
    near[1:, :] |= mine[:-1, :]
    near[:-1, :] |= mine[1:, :]
    near[:, 1:] |= mine[:, :-1]
    near[:, :-1] |= mine[:, 1:]
    free = np.flatnonzero(near & (grid == 0))
    if free.size:
        grid.flat[int(rng.choice(free))] = colour
        return True
    return False


def draw_model(
    class_name: str,
    random_state: int | np.random.Generator | None = None,
    style: WorkerStyle | None = None,
) -> IntArray:
    """One honest model of ``class_name`` drawn by its class rule and placed on the board.

    Parameters
    ----------
    class_name : str
        One of :data:`CLASSES`.
    random_state : int, numpy Generator or None
    style : WorkerStyle, optional
        The demonstrator's habits (default: a middle-of-the-road worker).

    Returns
    -------
    ndarray of int64, shape (81,)
        Row-major cell codes 0..4, at most 15 blocks of a colour; only the colours the
        class names, every required part present.
    """
    if class_name not in _RULES:
        raise ValueError(f"unknown class {class_name!r}; choose from {', '.join(CLASSES)}")
    rng = np.random.default_rng(random_state)
    style = style or WorkerStyle()
    grid, _ = _honest_grid(class_name, rng, style)
    return grid


def _honest_grid(
    class_name: str, rng: np.random.Generator, style: WorkerStyle
) -> tuple[IntArray, dict[str, float]]:
    drawn = _draw_shape(class_name, rng, style)
    grid = _place(drawn.shape, rng, bool(rng.random() < style.centred))
    edits = 0
    used = [k for k in range(1, N_COLOURS + 1) if (grid == k).any()]
    for _ in range(int(rng.poisson(style.sloppiness))):
        edits += _jitter(grid, int(rng.choice(used)), rng)
    n_named = sum(1 for name in PARTS[class_name] if name)
    traits = {
        "completeness": 1.0 - len(drawn.omitted) / n_named,
        "edits": float(edits),
        "blocks": float((grid > 0).sum()),
        "colours": float(len(used)),
        "symmetric": float(drawn.symmetric),
    }
    return grid.ravel(), traits


# --------------------------------------------------------------------------- names


def name_part(
    class_name: str, colour: int, rng: np.random.Generator, style: WorkerStyle | None = None
) -> str:
    """What a worker types for the part of ``colour`` (1..4) in a partially specified HIT.

    With probability ``style.canonical`` the system's word (:data:`PARTS`); otherwise a
    synonym (:data:`PART_SYNONYMS`), a described name ("big wheel") or the colour
    ("red part"), in 6 : 2 : 1 proportions (assumed); then a typing slip with probability
    ``style.misspell`` and the worker's casing.
    """
    style = style or WorkerStyle()
    canonical = PARTS[class_name][colour - 1] or "part"
    word = canonical
    if rng.random() >= style.canonical:
        kind = rng.choice(3, p=[6 / 9, 2 / 9, 1 / 9])
        synonyms = _synonyms(class_name, canonical)
        if kind == 0 and synonyms:
            word = str(rng.choice(list(synonyms)))
        elif kind == 2:
            word = _COLOUR_WORDS[colour - 1]
        else:
            base = str(rng.choice(list(synonyms))) if synonyms and rng.random() < 0.5 else canonical
            word = f"{rng.choice(list(_ADJECTIVES))} {base}"
    if rng.random() < style.misspell:
        word = misspell(word, rng)
    return _cased(word, style.case)


def variant_title(
    class_name: str, rng: np.random.Generator, style: WorkerStyle | None = None
) -> str:
    """A partially specified HIT's title: the class name or a variant (:data:`CLASS_VARIANTS`).

    Variants are misspelt with probability ``style.misspell`` and cased as the worker
    writes; the class name itself is used with probability ``style.title_canonical``.
    """
    style = style or WorkerStyle()
    word = class_name
    if rng.random() >= style.title_canonical:
        word = str(rng.choice(list(CLASS_VARIANTS[class_name])))
    if rng.random() < style.misspell:
        word = misspell(word, rng)
    return _cased(word, style.case)


# --------------------------------------------------------------------------- the dataset


@dataclass(frozen=True)
class CrowdDemonstrations:
    """Simulated answers to build HITs, as the platform would record them, plus the truth.

    Attributes
    ----------
    grids : ndarray of int64, shape (N, 81)
        Row-major 9 x 9 cell codes 0..4.
    classes : ndarray of str, shape (N,)
        The HIT's class (what the platform stores, spam included).
    parts : ndarray of str, shape (N, 4)
        Recorded part names per colour, ``""`` for an unused colour.
    titles : ndarray of str, shape (N,)
        The worker's title (``""`` or the class name when fully specified).
    true_parts : ndarray of str, shape (N, 4)
        The system's name of every colour the grid uses as a part (``""`` otherwise and
        for spam): what generated the grid.
    spam : ndarray of bool, shape (N,)
    spam_kind : ndarray of str, shape (N,)
        One of :data:`SPAM_KINDS`, ``""`` for honest work.
    accounts : ndarray of int64, shape (N,)
        The submitting account.
    operators : ndarray of int64, shape (N,)
        The person behind the account (ring accounts share one).
    quality : ndarray of float64, shape (N,)
        Latent quality (about standard normal for honest work, spam far below).
    traits : ndarray of float64, shape (N, 3)
        Traits raters' tastes weigh: blocks, colours used, left-right symmetry (0/1).
    specified : str
        ``"full"`` or ``"partial"``.
    source : str
        ``"crowd"`` or ``"local"``.
    """

    grids: IntArray
    classes: StrArray
    parts: StrArray
    titles: StrArray
    true_parts: StrArray
    spam: BoolArray
    spam_kind: StrArray
    accounts: IntArray
    operators: IntArray
    quality: FloatArray
    traits: FloatArray
    specified: str = "full"
    source: str = "crowd"

    def __len__(self) -> int:
        return int(self.grids.shape[0])

    def labelled(self) -> tuple[IntArray, StrArray, StrArray]:
        """``(grids, classes, parts)``, what the goal model trains on."""
        return self.grids, self.classes, self.parts

    def oracle_keys(self) -> StrArray:
        """Per demonstration, what generated its grid (the ceiling's oracle knowledge).

        Honest: ``class|red|yellow|green|blue`` with the system names of the parts drawn.
        Spam: ``<spam>|`` and the colours used (e.g. ``<spam>|1010``).
        """
        used = (self.grids[:, None, :] == np.arange(1, N_COLOURS + 1)[None, :, None]).any(axis=2)
        keys = []
        for i in range(len(self)):
            if self.spam[i]:
                keys.append("<spam>|" + "".join("1" if u else "0" for u in used[i]))
            else:
                keys.append("|".join([str(self.classes[i]), *map(str, self.true_parts[i])]))
        return np.asarray(keys, dtype=str)

    def ceiling(self) -> dict[str, float]:
        """:func:`accuracy_ceiling` of these demonstrations."""
        return accuracy_ceiling(self.classes, self.parts, self.oracle_keys())

    def take(self, rows: Any) -> CrowdDemonstrations:
        """The demonstrations at ``rows`` (an index array or boolean mask)."""
        idx = np.asarray(rows)
        return replace(
            self,
            **{
                name: getattr(self, name)[idx]
                for name in (
                    "grids",
                    "classes",
                    "parts",
                    "titles",
                    "true_parts",
                    "spam",
                    "spam_kind",
                    "accounts",
                    "operators",
                    "quality",
                    "traits",
                )
            },  # fmt: skip
        )


def _quality(traits: dict[str, float], skill: float, rng: np.random.Generator) -> float:
    """Latent quality of an honest model (weights assumed)."""
    size = (traits["blocks"] - 18.0) / 8.0
    return float(
        skill
        + 2.0 * (traits["completeness"] - 0.9)
        - 0.35 * traits["edits"]
        + 0.3 * np.tanh(size)
        + 0.25 * traits["symmetric"]
        + rng.normal(0.0, 0.35)
    )


def _spam_grid(kind: str, allowed: Sequence[int], rng: np.random.Generator) -> IntArray:
    """A spam answer: a straight line of 2..6 blocks of one colour ("minimal") or 3..30
    blocks scattered at random ("scatter"), in the ``allowed`` colours (sizes assumed)."""
    grid: IntArray = np.zeros(N_CELLS, dtype=np.int64)
    colours = np.asarray(allowed, dtype=np.int64)
    if kind == "minimal":
        n = int(rng.integers(2, 7))
        colour = int(rng.choice(colours))
        if rng.random() < 0.5:
            r, c = int(rng.integers(SIDE)), int(rng.integers(0, SIDE - n + 1))
            grid.reshape(SIDE, SIDE)[r, c : c + n] = colour
        else:
            r, c = int(rng.integers(0, SIDE - n + 1)), int(rng.integers(SIDE))
            grid.reshape(SIDE, SIDE)[r : r + n, c] = colour
        return grid
    n = int(rng.integers(3, 31))
    cells = rng.choice(N_CELLS, size=n, replace=False)
    values = rng.choice(colours, size=n)
    for k in colours:  # at most 15 of a colour
        extra = np.flatnonzero(values == k)[MAX_PER_COLOUR:]
        values[extra] = 0
    grid[cells] = values
    if not grid.any():
        grid[cells[0]] = colours[0]
    return grid


def _spam_traits(grid: IntArray, rng: np.random.Generator) -> tuple[float, list[float]]:
    g = grid.reshape(SIDE, SIDE)
    used = len(set(np.unique(grid).tolist()) - {0})
    q = float(rng.normal(-3.0, 0.4))
    return q, [float((grid > 0).sum()), float(used), float(np.array_equal(g, g[:, ::-1]))]


def _labels(
    class_name: str,
    grid: IntArray,
    spam: bool,
    specified: str,
    rng: np.random.Generator,
    style: WorkerStyle,
) -> tuple[list[str], str]:
    """Part names and title as the platform records them (title shares assumed)."""
    used = [(grid == k).any() for k in range(1, N_COLOURS + 1)]
    if specified == "full":
        names = [n if u else "" for n, u in zip(PARTS[class_name], used, strict=True)]
        title = class_name if rng.random() < 0.3 else ""
        return names, title
    if spam:
        names = [str(rng.choice(list(_JUNK))) if u else "" for u in used]
        title = str(rng.choice(list(_JUNK))) if rng.random() < 0.7 else class_name
        return names, title
    names = [name_part(class_name, k + 1, rng, style) if u else "" for k, u in enumerate(used)]
    return names, variant_title(class_name, rng, style)


def _chunks(total: int, rng: np.random.Generator) -> list[int]:
    """Split ``total`` (>= 2) into parts of 2..4."""
    out: list[int] = []
    left = total
    while left > 0:
        size = int(rng.integers(2, 5))
        if left - size == 1:
            size += 1 if size < 4 else -1
        size = min(size, left)
        out.append(size)
        left -= size
    return out


def crowd_demonstrations(
    n_per_class: int = 100,
    *,
    specified: str = "full",
    classes: Sequence[str] = CLASSES,
    config: CrowdConfig | None = None,
    random_state: int | np.random.Generator | None = None,
) -> CrowdDemonstrations:
    """Answers of a simulated crowd to ``n_per_class`` build HITs of every class.

    Parameters
    ----------
    n_per_class : int, default=100
        Build HITs per class (seed 000 §V-B posted 100 per class); one answer each.
    specified : {"full", "partial"}, default="full"
        Fully specified HITs name every part (names are the system's); partially
        specified ones let the worker name parts and title the model (free text).
    classes : sequence of str, default=CLASSES
        Classes to request (a subset of :data:`CLASSES`).
    config : CrowdConfig, optional
        Crowd parameters (defaults documented on :class:`CrowdConfig`).
    random_state : int, numpy Generator or None
        The same seed gives the same demonstrations.

    Returns
    -------
    CrowdDemonstrations
        ``len(classes) * n_per_class`` answers in HIT order (class by class).
    """
    if n_per_class < 1:
        raise ValueError("n_per_class must be >= 1")
    if specified not in ("full", "partial"):
        raise ValueError("specified must be 'full' or 'partial'")
    unknown = [c for c in classes if c not in _RULES]
    if unknown or not classes:
        raise ValueError(f"unknown classes {unknown}; choose from {', '.join(CLASSES)}")
    cfg = config or CrowdConfig()
    rng = np.random.default_rng(random_state)
    n = len(classes) * n_per_class
    hit_class = np.repeat(np.asarray(classes, dtype=str), n_per_class)

    workers = [_draw_worker(rng, cfg) for _ in range(cfg.n_workers)]
    weights = 1.0 / np.arange(1, cfg.n_workers + 1) ** cfg.activity
    weights = rng.permutation(weights / weights.sum())

    # which HITs get spam, and of what kind
    n_spam = int(round(cfg.spam_share * n))
    n_ring = int(round(cfg.ring_share * n_spam))
    n_ring = 0 if n_ring < 2 else n_ring
    kind = np.full(n, "", dtype=object)
    accounts = rng.choice(cfg.n_workers, size=n, p=weights).astype(np.int64)
    operators = accounts.copy()
    ring_grid: dict[int, IntArray] = {}
    free = np.ones(n, dtype=bool)
    next_account = cfg.n_workers + cfg.n_spam_accounts
    next_operator = next_account
    for want in _chunks(n_ring, rng) if n_ring else []:
        # one ring grid goes to HITs of one class (so that fully specified HITs accept it)
        by_class = [np.flatnonzero(free & (hit_class == c)) for c in classes]
        options = [i for i, rows in enumerate(by_class) if rows.size >= want]
        options = options or [i for i, rows in enumerate(by_class) if rows.size >= 2]
        if not options:
            break
        pool = by_class[int(rng.choice(options))]
        size = min(want, pool.size)
        rows = rng.choice(pool, size=size, replace=False)
        lo, hi = cfg.ring_accounts
        n_acc = max(size, int(rng.integers(lo, hi + 1)))
        ring_accounts = next_account + rng.choice(n_acc, size=size, replace=False)
        next_account += n_acc
        cls = str(hit_class[rows[0]])
        allowed = _allowed_colours(cls, specified)
        grid = _spam_grid("scatter" if rng.random() < 0.7 else "minimal", allowed, rng)
        for row, acc in zip(rows, ring_accounts, strict=True):
            kind[row] = "ring"
            accounts[row] = acc
            operators[row] = next_operator
            ring_grid[int(row)] = grid
            free[row] = False
        next_operator += 1
    lone = rng.choice(
        np.flatnonzero(free),
        size=min(n_spam - int((kind == "ring").sum()), int(free.sum())),
        replace=False,
    )
    for row in lone:
        kind[row] = "minimal" if rng.random() < cfg.minimal_share else "scatter"
        accounts[row] = operators[row] = cfg.n_workers + int(rng.integers(cfg.n_spam_accounts))

    grids = np.zeros((n, N_CELLS), dtype=np.int64)
    parts = np.full((n, N_COLOURS), "", dtype=object)
    true_parts = np.full((n, N_COLOURS), "", dtype=object)
    titles = np.full(n, "", dtype=object)
    quality = np.zeros(n)
    traits = np.zeros((n, 3))
    default = WorkerStyle()
    for i in range(n):
        cls = str(hit_class[i])
        spam = bool(kind[i])
        if spam:
            grid = (
                ring_grid[i].copy()
                if kind[i] == "ring"
                else _spam_grid(str(kind[i]), _allowed_colours(cls, specified), rng)
            )
            quality[i], row_traits = _spam_traits(grid, rng)
            traits[i] = row_traits
            style = default
        else:
            style = workers[int(accounts[i])]
            grid, t = _honest_grid(cls, rng, style)
            quality[i] = _quality(t, style.skill, rng)
            traits[i] = (t["blocks"], t["colours"], t["symmetric"])
            used = [(grid == k).any() for k in range(1, N_COLOURS + 1)]
            true_parts[i] = [p if u else "" for p, u in zip(PARTS[cls], used, strict=True)]
        grids[i] = grid
        names, title = _labels(cls, grid, spam, specified, rng, style)
        parts[i] = names
        titles[i] = title
    return CrowdDemonstrations(
        grids=grids,
        classes=hit_class.astype(str),
        parts=parts.astype(str),
        titles=titles.astype(str),
        true_parts=true_parts.astype(str),
        spam=kind != "",
        spam_kind=kind.astype(str),
        accounts=accounts,
        operators=operators,
        quality=quality,
        traits=traits,
        specified=specified,
        source="crowd",
    )


def _allowed_colours(class_name: str, specified: str) -> list[int]:
    """Colours a build answer may use: the HIT's named colours when fully specified."""
    if specified == "partial":
        return list(range(1, N_COLOURS + 1))
    return [k + 1 for k, name in enumerate(PARTS[class_name]) if name]


def local_demonstrations(
    n_demonstrators: int = 3,
    *,
    classes: Sequence[str] = CLASSES,
    random_state: int | np.random.Generator | None = None,
) -> CrowdDemonstrations:
    """Models by local demonstrators: one per class each, careful, fully specified.

    Seed 000 §V-B: three local participants (default ``n_demonstrators=3``) gave one
    example per class each. Assumed: they are careful (sloppiness at most 0.3 edits per
    model, no optional part left out), like detail and are more skilled than the average
    online worker (skill +0.5); nobody spams.

    Returns
    -------
    CrowdDemonstrations
        ``n_demonstrators * len(classes)`` models, demonstrator by demonstrator,
        ``source="local"``, ``specified="full"``.
    """
    if n_demonstrators < 1:
        raise ValueError("n_demonstrators must be >= 1")
    rng = np.random.default_rng(random_state)
    base = CrowdConfig()
    styles = [
        replace(
            _draw_worker(rng, base),
            sloppiness=float(rng.uniform(0.0, 0.3)),
            omit=0.0,
            detail=float(rng.uniform(0.4, 0.8)),
            skill=float(rng.normal(0.5, 0.3)),
        )
        for _ in range(n_demonstrators)
    ]
    rows: list[tuple[IntArray, str, list[str], float, tuple[float, float, float], int]] = []
    for d, style in enumerate(styles):
        for cls in classes:
            grid, t = _honest_grid(cls, rng, style)
            used = [(grid == k).any() for k in range(1, N_COLOURS + 1)]
            names = [p if u else "" for p, u in zip(PARTS[cls], used, strict=True)]
            q = _quality(t, style.skill, rng)
            rows.append((grid, cls, names, q, (t["blocks"], t["colours"], t["symmetric"]), d))
    m = len(rows)
    parts = np.asarray([r[2] for r in rows], dtype=str)
    return CrowdDemonstrations(
        grids=np.stack([r[0] for r in rows]),
        classes=np.asarray([r[1] for r in rows], dtype=str),
        parts=parts,
        titles=np.asarray([r[1] for r in rows], dtype=str),
        true_parts=parts.copy(),
        spam=np.zeros(m, dtype=bool),
        spam_kind=np.full(m, "", dtype=str),
        accounts=np.asarray([r[5] for r in rows], dtype=np.int64),
        operators=np.asarray([r[5] for r in rows], dtype=np.int64),
        quality=np.asarray([r[3] for r in rows], dtype=np.float64),
        traits=np.asarray([r[4] for r in rows], dtype=np.float64),
        specified="full",
        source="local",
    )


# --------------------------------------------------------------------------- raters


@dataclass(frozen=True)
class RaterConfig:
    """Parameters of the simulated rate-HIT crowd, each with where its value comes from.

    Attributes
    ----------
    models_per_hit : int, default=10
        Models shown together, all of one class (seed 000 §III-C, §V-B).
    ratings_per_model : int, default=5
        Raters per rate HIT (assignments). Assumed (not given by seed 000).
    n_raters : int, default=60
        Rater accounts. Assumed.
    leniency_sd : float, default=0.5
        Sd of a rater's constant offset (harsh or lenient). Assumed.
    taste_sd : float, default=0.3
        Sd of a rater's weights on the standardised traits (blocks, colours, symmetry):
        some like big colourful models, others small tidy ones. Assumed.
    noise_sd : float, default=0.6
        Sd of the per-rating noise. Assumed.
    cuts : tuple of float, default=(-1.5, -0.5, 0.5, 1.5)
        Thresholds of the latent score between ratings 1|2, 2|3, 3|4, 4|5. Assumed.
    spam_share : float, default=0.1
        Share of rater accounts that click at random (uniform 1..5, or one value for the
        whole HIT). Assumed, at the scale of the build spam share.
    """

    models_per_hit: int = 10
    ratings_per_model: int = 5
    n_raters: int = 60
    leniency_sd: float = 0.5
    taste_sd: float = 0.3
    noise_sd: float = 0.6
    cuts: tuple[float, float, float, float] = (-1.5, -0.5, 0.5, 1.5)
    spam_share: float = 0.1

    def __post_init__(self) -> None:
        if self.models_per_hit < 1 or self.ratings_per_model < 1:
            raise ValueError("models_per_hit and ratings_per_model must be >= 1")
        if self.n_raters < self.ratings_per_model:
            raise ValueError("n_raters must be >= ratings_per_model (distinct raters per HIT)")
        if not 0.0 <= self.spam_share <= 1.0:
            raise ValueError("spam_share must lie in [0, 1]")
        if list(self.cuts) != sorted(self.cuts):
            raise ValueError("cuts must be increasing")


@dataclass(frozen=True)
class Ratings:
    """Simulated answers to rate HITs, one row per (rater, model) rating.

    Attributes
    ----------
    model : ndarray of int64, shape (R,)
        Row of the rated demonstration.
    rater : ndarray of int64, shape (R,)
    hit : ndarray of int64, shape (R,)
        The rate HIT (ten models of one class).
    rating : ndarray of int64, shape (R,)
        1 (poor) .. 5 (excellent).
    rater_spam : ndarray of bool, shape (n_raters,)
        Which rater accounts click at random.
    """

    model: IntArray
    rater: IntArray
    hit: IntArray
    rating: IntArray
    rater_spam: BoolArray


def simulate_ratings(
    demos: CrowdDemonstrations,
    *,
    config: RaterConfig | None = None,
    random_state: int | np.random.Generator | None = None,
) -> Ratings:
    """Rate every demonstration as the platform's rate HITs would (seed 000 §III-C).

    Demonstrations of each class are shuffled into HITs of ``models_per_hit``; each HIT
    is taken by ``ratings_per_model`` distinct raters, who rate all its models. An honest
    rater r rates model i

        cut(quality_i + leniency_r + taste_r . z(traits_i) + noise),

    where ``z`` standardises the traits over all demonstrations; a spam rater answers a
    HIT with uniform random ratings or one value for all ten.

    Returns
    -------
    Ratings
    """
    cfg = config or RaterConfig()
    rng = np.random.default_rng(random_state)
    leniency = rng.normal(0.0, cfg.leniency_sd, cfg.n_raters)
    taste = rng.normal(0.0, cfg.taste_sd, (cfg.n_raters, demos.traits.shape[1]))
    rater_spam = rng.random(cfg.n_raters) < cfg.spam_share
    sd = demos.traits.std(axis=0)
    z = (demos.traits - demos.traits.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    cuts = np.asarray(cfg.cuts)
    out_model, out_rater, out_hit, out_rating = [], [], [], []
    hit_id = 0
    for cls in dict.fromkeys(demos.classes.tolist()):
        rows = rng.permutation(np.flatnonzero(demos.classes == cls))
        for start in range(0, rows.size, cfg.models_per_hit):
            models = rows[start : start + cfg.models_per_hit]
            raters = rng.choice(cfg.n_raters, size=cfg.ratings_per_model, replace=False)
            for r in raters:
                if rater_spam[r]:
                    if rng.random() < 0.5:
                        values = rng.integers(1, 6, models.size)
                    else:
                        values = np.full(models.size, int(rng.integers(1, 6)))
                else:
                    latent = (
                        demos.quality[models]
                        + leniency[r]
                        + z[models] @ taste[r]
                        + rng.normal(0.0, cfg.noise_sd, models.size)
                    )
                    values = 1 + np.searchsorted(cuts, latent)
                out_model.append(models)
                out_rater.append(np.full(models.size, r))
                out_hit.append(np.full(models.size, hit_id))
                out_rating.append(values)
            hit_id += 1
    return Ratings(
        model=np.concatenate(out_model).astype(np.int64),
        rater=np.concatenate(out_rater).astype(np.int64),
        hit=np.concatenate(out_hit).astype(np.int64),
        rating=np.concatenate(out_rating).astype(np.int64),
        rater_spam=rater_spam,
    )


def satisfaction(ratings: Ratings, n_models: int) -> FloatArray:
    """Mean rating per model (NaN where a model has no rating), shape ``(n_models,)``."""
    total = np.bincount(ratings.model, weights=ratings.rating, minlength=n_models)
    count = np.bincount(ratings.model, minlength=n_models)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean: FloatArray = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return mean


# --------------------------------------------------------------------------- analysis


def normalise_translation(grids: Any) -> list[bytes]:
    """A key per grid equal for grids that are the same model shifted on the board.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)

    Returns
    -------
    list of bytes, length N
        The cropped model (its bounding box) with its shape, as bytes.
    """
    arr = np.asarray(grids, dtype=np.int64).reshape(-1, SIDE, SIDE)
    keys = []
    for g in arr:
        rows = np.flatnonzero(g.any(axis=1))
        cols = np.flatnonzero(g.any(axis=0))
        if rows.size == 0:
            keys.append(b"empty")
            continue
        crop = g[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1].astype(np.int8)
        keys.append(bytes(crop.shape) + crop.tobytes())
    return keys


def distinct_up_to_translation(grids: Any) -> int:
    """How many different models ``grids`` hold when shifted copies count once."""
    return len(set(normalise_translation(grids)))


def duplicate_share(demos: CrowdDemonstrations) -> float:
    """Share of the spam whose exact grid was also submitted by another account."""
    if not demos.spam.any():
        return 0.0
    keys = [g.tobytes() for g in demos.grids]
    owners: dict[bytes, set[int]] = {}
    for k, acc in zip(keys, demos.accounts.tolist(), strict=True):
        owners.setdefault(k, set()).add(acc)
    dup = [len(owners[keys[i]]) > 1 for i in np.flatnonzero(demos.spam)]
    return float(np.mean(dup))


def accuracy_ceiling(classes: Any, parts: Any, oracle: Any) -> dict[str, float]:
    """The accuracy the labels' noise allows, for every metric of the evaluation.

    The predictor considered knows, for every demonstration, ``oracle[i]``: what
    generated it (see :meth:`CrowdDemonstrations.oracle_keys`), and predicts the label
    most often recorded with that knowledge. That is the Bayes-optimal predictor given
    the generating variables (here with the empirical label frequencies, so it is the
    ceiling on these very data): no predictor that sees only the grid, which is a
    function of those variables and noise, can beat it on average. For example "all
    four" can be no better than the share of demonstrations whose four recorded names
    are the most frequent ones for what was built.

    Parameters
    ----------
    classes : array-like of str, shape (N,)
        Recorded class labels.
    parts : array-like of str, shape (N, 4)
        Recorded part names.
    oracle : array-like of hashable, shape (N,)
        The oracle's knowledge per demonstration.

    Returns
    -------
    dict
        ``"class"``, each colour name, ``"all four"`` (the four names at once) and
        ``"missing"`` (per-colour names over the used colours, pooled): accuracies in
        [0, 1].
    """
    y_c = np.asarray(classes, dtype=str)
    y_p = np.asarray(parts, dtype=str)
    keys = np.asarray([str(k) for k in oracle], dtype=str)
    if not (y_c.shape[0] == y_p.shape[0] == keys.shape[0]) or y_p.shape[1:] != (N_COLOURS,):
        raise ValueError("classes (N,), parts (N, 4) and oracle (N,) must agree")
    n = keys.shape[0]
    if n == 0:
        raise ValueError("no demonstrations")
    _, group = np.unique(keys, return_inverse=True)

    def hits(labels: StrArray, rows: IntArray | None = None) -> int:
        g = group if rows is None else group[rows]
        lab = labels if rows is None else labels[rows]
        if g.size == 0:
            return 0
        _, code = np.unique(lab, return_inverse=True)
        pairs, counts = np.unique(np.stack([g, code]), axis=1, return_counts=True)
        best = np.zeros(int(g.max()) + 1, dtype=np.int64)
        np.maximum.at(best, pairs[0], counts)
        return int(best.sum())

    out: dict[str, float] = {"class": hits(y_c) / n}
    used_hits = used_total = 0
    for k, colour in enumerate(COLOURS):
        out[colour] = hits(y_p[:, k]) / n
        rows = np.flatnonzero(y_p[:, k] != "")
        used_hits += hits(y_p[:, k], rows)
        used_total += rows.size
    joined = np.asarray(["\x1f".join(row) for row in y_p.tolist()], dtype=str)
    out["all four"] = hits(joined) / n
    out["missing"] = used_hits / used_total if used_total else float("nan")
    return out
