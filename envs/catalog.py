"""The scene catalog: texture sets, layouts, lighting set-ups and kitchens (a layout + a texture set).

Ids are stable strings (``T03``, ``L02``, ``S1``, ``K04``); splits draw from pools of them, and the
unseen pools (``UNSEEN_*``) share no texture image and no layout with the seen ones, so a model
tested on ``sim-epic/unseen`` has never seen those kitchens in training.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Surface:
    """A texture for one surface: a robosuite texture file name, or a procedural MuJoCo texture."""

    file: str | None = None  # robosuite/models/assets/textures/<file>
    builtin: str | None = None  # "checker" | "gradient" | "flat"
    rgb1: tuple[float, float, float] = (0.8, 0.8, 0.8)
    rgb2: tuple[float, float, float] = (0.5, 0.5, 0.5)
    repeat: tuple[float, float] = (1.0, 1.0)  # texture repeats per metre

    @property
    def key(self) -> str:
        if self.file:
            return self.file.removesuffix(".png")
        colours = "-".join(f"{c:.2f}" for c in (*self.rgb1, *self.rgb2))
        return f"{self.builtin}-{colours}"


@dataclass(frozen=True)
class TextureSet:
    """Counter top, wall and floor textures of one kitchen look."""

    id: str
    counter: Surface
    wall: Surface
    floor: Surface

    def surfaces(self) -> tuple[Surface, Surface, Surface]:
        return (self.counter, self.wall, self.floor)


@dataclass(frozen=True)
class Layout:
    """Where the workspace sits on the counter and how the room around it is arranged.

    ``offset`` shifts the task objects (m, counter frame); ``mirror`` (+1 / -1) flips their
    arrangement left/right; ``slots`` are the resting places of the objects a task does not use;
    ``wall_x`` is the back wall's distance; ``side_wall`` is -1 / +1 for a wall on that side, 0 none;
    ``decor`` are static props (kind, x, y).
    """

    id: str
    offset: tuple[float, float]
    mirror: int
    slots: tuple[tuple[float, float], ...]
    wall_x: float
    side_wall: int
    decor: tuple[tuple[str, float, float], ...]


@dataclass(frozen=True)
class Lighting:
    """Two directional lights (direction, diffuse) plus the headlight's ambient and diffuse levels."""

    id: str
    key_dir: tuple[float, float, float]
    key_rgb: tuple[float, float, float]
    fill_dir: tuple[float, float, float]
    fill_rgb: tuple[float, float, float]
    ambient: float
    headlight: float


def _png(name: str, repeat=(1.5, 1.5)) -> Surface:
    return Surface(file=f"{name}.png", repeat=repeat)


def _checker(rgb1, rgb2, repeat=(2.5, 2.5)) -> Surface:
    return Surface(builtin="checker", rgb1=rgb1, rgb2=rgb2, repeat=repeat)


TEXTURE_SETS: dict[str, TextureSet] = {
    t.id: t
    for t in (
        TextureSet("T00", _png("light-wood"), _png("white-bricks"), _png("light-gray-floor-tile")),
        TextureSet("T01", _png("dark-wood"), _png("cream-plaster"), _checker((0.75, 0.72, 0.66), (0.55, 0.52, 0.47))),
        TextureSet("T02", _png("gray-woodgrain"), _png("light-gray-plaster"), _png("wood-tiles")),
        TextureSet("T03", _png("steel-brushed"), _png("white-bricks"), _checker((0.2, 0.2, 0.22), (0.8, 0.8, 0.78))),
        TextureSet("T04", _png("red-wood"), _png("yellow-plaster"), _png("light-gray-floor-tile")),
        TextureSet("T05", _png("light-wood"), _png("gray-plaster"), _png("wood-tiles")),
        TextureSet("T06", _png("blue-wood"), _png("white-plaster"), _checker((0.62, 0.5, 0.38), (0.45, 0.35, 0.27))),
        TextureSet("T07", _png("green-wood"), _png("cream-plaster"), _png("light-gray-floor-tile")),
        TextureSet("T08", _png("gray-felt"), _png("light-gray-plaster"), _checker((0.75, 0.72, 0.66), (0.55, 0.52, 0.47))),
        # unseen: none of these images or colours appears above
        TextureSet("T09", _png("ceramic"), _png("pink-plaster"), _checker((0.3, 0.35, 0.5), (0.85, 0.85, 0.9))),
        TextureSet("T10", _png("steel-scratched"), _png("wood-varnished-panels"), _png("dirt")),
        TextureSet("T11", _png("brass-ambra"), _png("clay"), _checker((0.55, 0.2, 0.15), (0.9, 0.85, 0.75))),
    )
}

LAYOUTS: dict[str, Layout] = {
    lay.id: lay
    for lay in (
        Layout("L00", (0.00, 0.00), 1, ((0.20, 0.32), (0.22, -0.30), (-0.22, -0.36)), -1.05, 0, (("bottle", 0.30, -0.45), ("board", 0.02, 0.47))),
        Layout("L01", (0.02, 0.03), -1, ((0.22, -0.33), (0.18, 0.30), (-0.20, 0.37)), -0.95, 1, (("bottle", 0.32, 0.44), ("jar", 0.28, -0.46))),
        Layout("L02", (-0.02, -0.03), 1, ((0.24, 0.26), (0.20, -0.36), (-0.24, 0.38)), -1.15, -1, (("board", 0.05, -0.47), ("jar", 0.30, 0.45))),
        Layout("L03", (0.03, 0.02), -1, ((0.18, 0.36), (0.24, -0.26), (-0.20, -0.37)), -1.00, 0, (("bottle", 0.33, 0.47), ("bottle", 0.30, -0.46))),
        Layout("L04", (-0.01, 0.04), 1, ((0.23, -0.34), (0.20, 0.32), (-0.23, -0.38)), -1.10, 1, (("jar", 0.31, -0.44), ("board", 0.0, 0.47))),
        Layout("L05", (0.01, -0.04), -1, ((0.21, 0.35), (0.22, -0.32), (-0.21, 0.38)), -0.90, -1, (("board", 0.06, 0.47), ("bottle", 0.32, -0.45))),
        # unseen layouts
        Layout("L06", (0.04, 0.05), 1, ((0.25, -0.22), (0.14, 0.36), (-0.25, -0.30)), -1.25, 1, (("jar", 0.33, 0.38), ("jar", 0.3, -0.47), ("bottle", -0.2, 0.47))),
        Layout("L07", (-0.03, -0.05), -1, ((0.14, -0.37), (0.26, 0.22), (-0.26, 0.30)), -0.85, -1, (("bottle", 0.25, 0.47), ("board", 0.2, -0.47), ("jar", -0.22, -0.47))),
    )
}

LIGHTINGS: dict[str, Lighting] = {
    li.id: li
    for li in (
        Lighting("S0", (-0.3, -0.2, -1.0), (0.65, 0.65, 0.62), (0.6, 0.4, -0.7), (0.25, 0.25, 0.27), 0.25, 0.15),
        Lighting("S1", (0.4, 0.5, -0.9), (0.7, 0.62, 0.5), (-0.5, -0.3, -0.6), (0.2, 0.22, 0.28), 0.2, 0.15),
        Lighting("S2", (0.0, 0.0, -1.0), (0.55, 0.58, 0.65), (0.8, 0.0, -0.5), (0.3, 0.3, 0.3), 0.3, 0.2),
        Lighting("S3", (-0.6, 0.6, -0.8), (0.75, 0.7, 0.6), (0.3, -0.6, -0.7), (0.15, 0.15, 0.2), 0.2, 0.1),
        Lighting("S4", (0.5, -0.5, -0.8), (0.5, 0.5, 0.5), (-0.4, 0.4, -0.8), (0.35, 0.33, 0.3), 0.3, 0.2),
        Lighting("S5", (0.2, 0.3, -1.0), (0.8, 0.75, 0.7), (0.0, -1.0, -0.4), (0.2, 0.2, 0.2), 0.15, 0.12),
    )
}


@dataclass(frozen=True)
class Kitchen:
    """A kitchen is a layout with a texture set; sim-epic's seen/unseen split is by kitchen."""

    id: str
    layout: str
    textures: str


KITCHENS: dict[str, Kitchen] = {
    k.id: k
    for k in (
        Kitchen("K00", "L00", "T00"),
        Kitchen("K01", "L01", "T01"),
        Kitchen("K02", "L02", "T02"),
        Kitchen("K03", "L03", "T03"),
        Kitchen("K04", "L04", "T04"),
        Kitchen("K05", "L05", "T05"),
        Kitchen("K06", "L00", "T06"),
        Kitchen("K07", "L02", "T07"),
        Kitchen("K08", "L04", "T08"),
        Kitchen("K09", "L06", "T09"),
        Kitchen("K10", "L07", "T10"),
        Kitchen("K11", "L06", "T11"),
    )
}
SEEN_KITCHENS = tuple(f"K{i:02d}" for i in range(9))
UNSEEN_KITCHENS = ("K09", "K10", "K11")
SEEN_TEXTURES = tuple(sorted({KITCHENS[k].textures for k in SEEN_KITCHENS}))
SEEN_LAYOUTS = tuple(sorted({KITCHENS[k].layout for k in SEEN_KITCHENS}))
UNSEEN_TEXTURES = tuple(sorted({KITCHENS[k].textures for k in UNSEEN_KITCHENS}))
UNSEEN_LAYOUTS = tuple(sorted({KITCHENS[k].layout for k in UNSEEN_KITCHENS}))
