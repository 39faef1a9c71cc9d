"""The paper's classes and part names (seed 000), shared by the generators (PURE)."""

from __future__ import annotations

#: The paper's classes (eight of experiment 1 plus the scenario's tree).
CLASSES = ("car", "person", "house", "flower", "fish", "snake", "turtle", "chick", "tree")

#: Canonical part name per colour (red, yellow, green, blue); ``""``: colour unused.
PARTS: dict[str, tuple[str, str, str, str]] = {
    "car": ("body", "window", "", "wheel"),
    "person": ("body", "head", "legs", "arms"),
    "house": ("roof", "window", "door", "wall"),
    "flower": ("petal", "center", "stem", ""),
    "fish": ("body", "eye", "fin", "tail"),
    "snake": ("tongue", "eye", "body", ""),
    "turtle": ("", "head", "shell", "legs"),
    "chick": ("beak", "body", "", "legs"),
    "tree": ("fruit", "trunk", "leaves", ""),
}

#: Names some workers use instead of the canonical one.
SYNONYMS: dict[str, tuple[str, ...]] = {
    "wheel": ("wheels", "tire"),
    "window": ("windows",),
    "body": ("torso",),
    "arms": ("hands",),
    "legs": ("feet",),
    "roof": ("rooftop",),
    "wall": ("walls",),
    "petal": ("petals",),
    "center": ("pistil",),
    "fin": ("fins",),
    "shell": ("carapace",),
    "leaves": ("crown",),
    "fruit": ("apple",),
}

#: Colours a worker may leave out (index 0 red .. 3 blue).
OPTIONAL: dict[str, tuple[int, ...]] = {
    "car": (1,),
    "person": (3,),
    "house": (1,),
    "flower": (1,),
    "fish": (1, 2),
    "snake": (0,),
    "turtle": (),
    "chick": (3,),
    "tree": (0,),
}
