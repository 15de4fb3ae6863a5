"""One MuJoCo world for every sim clip: a kitchen counter, four objects, a Panda and a human hand.

The world is compiled once per process (about a second) and re-dressed per clip by writing model
fields: which material each surface uses (texture set), wall and prop positions (layout), light
directions and colours (lighting), object colours, skin tone. So one ``mujoco.Renderer`` serves
every clip. Embodiments live in their own geom groups so either can be hidden without touching any
other pixel: no light casts shadows and no surface reflects, hence a hidden body leaves no trace.

World frame: the counter top is the plane z = ``COUNTER_TOP`` centred on x = y = 0; the Panda
stands on a pedestal at ``ROBOT_BASE`` (the -x side, where the person stands too); +x points away
from the person ("forward"), toward the fixed camera.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from h2r_bench.envs import hand as hand_mod  # noqa: E402
from h2r_bench.calibration import SIM_ROBOT_BASE  # noqa: E402
from h2r_bench.envs.catalog import KITCHENS, LAYOUTS, LIGHTINGS, TEXTURE_SETS, Surface  # noqa: E402

COUNTER_TOP = 0.80
COUNTER_HALF = (0.47, 0.77)
# (-0.56, 0, COUNTER_TOP): the Panda's pedestal on the counter's -x side. Its one home is the calibration
# module, since every sim clip's calibration publishes it (tests/envs/test_sim_catalog.py ties it to COUNTER_TOP).
ROBOT_BASE = SIM_ROBOT_BASE
LOWPOLY_DIR = Path(__file__).parent / "assets" / "panda_lowpoly"  # written by `python -m h2r_bench.envs.lowpoly`
TIMESTEP = 1.0 / 480.0  # 60 physics steps per protocol frame at 8 FPS

OBJECTS = ("cube", "cup", "plate", "box")
# Resting height of each object's body origin above the counter top.
OBJECT_REST_Z = {"cube": 0.0225, "cup": 0.045, "plate": 0.009, "box": 0.045}
CUBE_HALF = 0.0225
CUP_RADIUS, CUP_HALF_HEIGHT = 0.032, 0.045
PLATE_RADIUS, PLATE_HALF_HEIGHT = 0.095, 0.009
BOX_HALF = (0.05, 0.07, 0.045)
DECOR = ("bottle0", "bottle1", "jar0", "jar1", "board0")

GROUP_SCENE, GROUP_HIDDEN, GROUP_ROBOT, GROUP_HAND = 0, 3, 4, hand_mod.HAND_GEOM_GROUP
LABEL_SCENE, LABEL_HAND, LABEL_ROBOT = 0, 1, 2

OBJECT_PALETTE = {
    "cube": ((0.85, 0.15, 0.12), (0.1, 0.45, 0.85), (0.95, 0.75, 0.1), (0.15, 0.65, 0.25)),
    "cup": ((0.95, 0.95, 0.92), (0.2, 0.45, 0.75), (0.85, 0.35, 0.2), (0.3, 0.6, 0.45)),
    "plate": ((0.96, 0.96, 0.94), (0.85, 0.88, 0.93), (0.95, 0.9, 0.75), (0.55, 0.7, 0.8)),
    "box": ((0.72, 0.55, 0.35), (0.6, 0.45, 0.3), (0.35, 0.5, 0.7), (0.8, 0.65, 0.45)),
}
CABINET_COLORS = ((0.92, 0.92, 0.9), (0.3, 0.35, 0.42), (0.55, 0.4, 0.28), (0.7, 0.75, 0.72), (0.25, 0.25, 0.27))


def robosuite_textures_dir() -> Path:
    import robosuite

    return Path(robosuite.__file__).parent / "models" / "assets" / "textures"


def _surfaces() -> dict[str, Surface]:
    out: dict[str, Surface] = {}
    for textures in TEXTURE_SETS.values():
        for s in textures.surfaces():
            out.setdefault(s.key, s)
    return out


def _asset_xml() -> str:
    tex_dir = robosuite_textures_dir()
    parts = []
    for key, s in _surfaces().items():
        if s.file:
            parts.append(f'<texture name="tex_{key}" type="2d" file="{tex_dir / s.file}"/>')
        else:
            rgb1, rgb2 = " ".join(map(str, s.rgb1)), " ".join(map(str, s.rgb2))
            parts.append(f'<texture name="tex_{key}" type="2d" builtin="{s.builtin}" rgb1="{rgb1}" rgb2="{rgb2}" width="256" height="256"/>')
    made: set[str] = set()
    for textures in TEXTURE_SETS.values():
        for role, s in zip(("counter", "wall", "floor"), textures.surfaces(), strict=True):
            name = f"mat_{role}_{s.key}"
            if name in made:
                continue
            made.add(name)
            rep = " ".join(map(str, s.repeat))
            parts.append(f'<material name="{name}" texture="tex_{s.key}" texrepeat="{rep}" texuniform="true" specular="0.1" shininess="0.1" reflectance="0"/>')
    for name in ("cube", "cup", "cup_inner", "plate", "plate_rim", "box", "box_tape", "cabinet", "pedestal", "decor_glass", "decor_lid", "decor_board", "decor_jar"):
        parts.append(f'<material name="mat_{name}" rgba="0.8 0.8 0.8 1" specular="0.2" shininess="0.3" reflectance="0"/>')
    parts.append(hand_mod.hand_asset_xml())
    return "<asset>" + "".join(parts) + "</asset>"


def _objects_xml() -> str:
    c, r, h, pr, ph, b = CUBE_HALF, CUP_RADIUS, CUP_HALF_HEIGHT, PLATE_RADIUS, PLATE_HALF_HEIGHT, BOX_HALF
    common = 'group="0" condim="4" friction="1.0 0.01 0.001" solref="0.01 1"'
    return "".join(
        [
            f'<body name="cube" pos="0.0 0.0 {COUNTER_TOP + c}"><freejoint name="cube_joint"/>'
            f'<geom name="cube_geom" type="box" size="{c} {c} {c}" mass="0.05" material="mat_cube" {common}/></body>',
            f'<body name="cup" pos="0.1 0.1 {COUNTER_TOP + h}"><freejoint name="cup_joint"/>'
            f'<geom name="cup_geom" type="cylinder" size="{r} {h}" mass="0.12" material="mat_cup" {common}/>'
            f'<geom name="cup_inner" type="cylinder" size="{r - 0.005} 0.001" pos="0 0 {h}" material="mat_cup_inner" contype="0" conaffinity="0" group="0"/>'
            f'<geom name="cup_handle" type="capsule" fromto="{r - 0.002} 0 0.025 {r + 0.02} 0 0.012" size="0.006" mass="0.005" material="mat_cup" {common}/>'
            f'<geom name="cup_handle2" type="capsule" fromto="{r + 0.02} 0 0.012 {r + 0.02} 0 -0.02" size="0.006" mass="0.005" material="mat_cup" {common}/>'
            f'<geom name="cup_handle3" type="capsule" fromto="{r + 0.02} 0 -0.02 {r - 0.002} 0 -0.03" size="0.006" mass="0.005" material="mat_cup" {common}/>'
            "</body>",
            f'<body name="plate" pos="0.2 -0.1 {COUNTER_TOP + ph}"><freejoint name="plate_joint"/>'
            f'<geom name="plate_geom" type="cylinder" size="{pr} {ph}" mass="0.3" material="mat_plate" {common}/>'
            f'<geom name="plate_well" type="cylinder" size="{pr - 0.03} 0.0008" pos="0 0 {ph}" material="mat_plate_rim" contype="0" conaffinity="0" group="0"/>'
            "</body>",
            f'<body name="box" pos="-0.1 -0.2 {COUNTER_TOP + b[2]}"><freejoint name="box_joint"/>'
            f'<geom name="box_geom" type="box" size="{b[0]} {b[1]} {b[2]}" mass="0.35" material="mat_box" {common}/>'
            f'<geom name="box_tape" type="box" size="{b[0] + 0.0005} 0.012 {b[2] + 0.0005}" material="mat_box_tape" contype="0" conaffinity="0" group="0"/>'
            "</body>",
        ]
    )


# Walls are planes (a box face would stretch a 2-D texture): name, half sizes, position, normal.
_WALLS = (
    ("wall_back", "4 1.6 0.1", "-1.05 0 1.6", "1 0 0"),
    ("wall_front", "4 1.6 0.1", "2.4 0 1.6", "-1 0 0"),
    ("wall_left", "4 1.6 0.1", "0 2.2 1.6", "0 -1 0"),
    ("wall_right", "4 1.6 0.1", "0 -2.2 1.6", "0 1 0"),
)


def _room_xml() -> str:
    t = COUNTER_TOP
    wall_mat = f"mat_wall_{next(iter(TEXTURE_SETS.values())).wall.key}"
    hx, hy = COUNTER_HALF
    nocol = 'contype="0" conaffinity="0" group="0"'
    base = ROBOT_BASE
    decor = []
    for name in DECOR:
        if name.startswith("bottle"):
            decor.append(f'<geom name="{name}" type="cylinder" size="0.032 0.11" pos="0 0 -10" material="mat_decor_glass" {nocol}/>')
            decor.append(f'<geom name="{name}_neck" type="capsule" size="0.012 0.04" pos="0 0 -10" material="mat_decor_glass" {nocol}/>')
        elif name.startswith("jar"):
            decor.append(f'<geom name="{name}" type="cylinder" size="0.045 0.06" pos="0 0 -10" material="mat_decor_jar" {nocol}/>')
            decor.append(f'<geom name="{name}_neck" type="cylinder" size="0.047 0.012" pos="0 0 -10" material="mat_decor_lid" {nocol}/>')
        else:
            decor.append(f'<geom name="{name}" type="box" size="0.16 0.08 0.01" pos="0 0 -10" material="mat_decor_board" {nocol}/>')
            decor.append(f'<geom name="{name}_neck" type="box" size="0.001 0.001 0.001" pos="0 0 -10" material="mat_decor_board" {nocol}/>')
    return "".join(
        [
            '<light name="key" directional="true" castshadow="false" pos="0 0 3" dir="0 0 -1"/>',
            '<light name="fill" directional="true" castshadow="false" pos="0 0 3" dir="0 0 -1"/>',
            f'<geom name="floor" type="plane" size="4 4 0.1" material="mat_floor_{next(iter(TEXTURE_SETS.values())).floor.key}" group="0"/>',
            f'<geom name="counter_top" type="box" size="{hx} {hy} 0.02" pos="0 0 {t - 0.02}" material="mat_counter_{next(iter(TEXTURE_SETS.values())).counter.key}" group="0"/>',
            # thick invisible slab under the top, so nothing pressed onto the counter tunnels through it
            f'<geom name="counter_slab" type="box" size="{hx} {hy} 0.1" pos="0 0 {t - 0.1}" group="{GROUP_HIDDEN}" rgba="0 0 0 0"/>',
            f'<geom name="cabinet" type="box" size="{hx - 0.03} {hy - 0.03} {(t - 0.04) / 2}" pos="0.0 0 {(t - 0.04) / 2}" material="mat_cabinet" {nocol}/>',
            *(
                f'<geom name="{name}" type="plane" size="{size}" pos="{pos}" zaxis="{axis}" material="{wall_mat}" {nocol}/>'
                for name, size, pos, axis in _WALLS
            ),
            f'<geom name="robot_pedestal" type="box" size="0.11 0.12 {base[2] / 2}" pos="{base[0]} {base[1]} {base[2] / 2}" material="mat_pedestal" {nocol}/>',
            *decor,
            '<camera name="view" mode="fixed" pos="1 0 1.3" fovy="45"/>',
        ]
    )


def _quiet_robosuite_import() -> None:
    """Import robosuite without its start-up warnings (private macro file, optional robots, mink IK)."""
    import logging

    logger = logging.getLogger("robosuite_logs")
    quiet = logging.Filter()
    quiet.filter = lambda record: record.levelno > logging.WARNING  # type: ignore[method-assign]
    logger.addFilter(quiet)
    try:
        import robosuite.models  # noqa: F401
    finally:
        logger.removeFilter(quiet)


def panda_xml_root() -> ET.Element:
    """robosuite's Panda with its gripper as one MJCF tree (names prefixed robot0_ / gripper0_)."""
    _quiet_robosuite_import()
    from robosuite.models.grippers import PandaGripper
    from robosuite.models.robots import Panda

    robot = Panda(idn=0)
    robot.add_gripper(PandaGripper(idn=0))
    return robot.root


def lowpoly_path(mesh_name: str) -> Path:
    """The low-poly copy of one Panda visual mesh (see h2r_bench.envs.lowpoly)."""
    return LOWPOLY_DIR / f"{mesh_name}.obj"


def panda_parts(lowpoly: bool = True) -> tuple[list[ET.Element], list[ET.Element], list[ET.Element]]:
    """(assets, actuators, worldbody children) of the Panda, on its pedestal; visual meshes low-poly."""
    root = panda_xml_root()
    base = root.find("worldbody").find("body")
    base.set("pos", " ".join(map(str, ROBOT_BASE)))
    assets = list(root.find("asset"))
    if lowpoly:
        for mesh in assets:
            if mesh.tag == "mesh" and lowpoly_path(mesh.get("name")).is_file():
                mesh.set("file", str(lowpoly_path(mesh.get("name"))))
    return assets, list(root.find("actuator")), list(root.find("worldbody"))


def build_world_xml(lowpoly: bool = True) -> str:
    """The MJCF of the whole world (absolute paths to robosuite's meshes and textures)."""
    assets, actuators, robot_bodies = panda_parts(lowpoly)
    xml = (
        '<mujoco model="h2r_kitchen"><compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic" impratio="5"/>'
        '<visual><quality offsamples="0" shadowsize="0"/><global offwidth="640" offheight="480"/>'
        '<headlight ambient="0.2 0.2 0.2" diffuse="0.2 0.2 0.2" specular="0 0 0"/><map znear="0.01"/></visual>'
        f"{_asset_xml()}<worldbody>{_room_xml()}{_objects_xml()}{hand_mod.hand_body_xml()}</worldbody>"
        "<actuator/></mujoco>"
    )
    root = ET.fromstring(xml)
    asset, worldbody, actuator = root.find("asset"), root.find("worldbody"), root.find("actuator")
    for el in assets:
        asset.append(el)
    for el in robot_bodies:
        worldbody.append(el)
    for el in actuators:
        actuator.append(el)
    return ET.tostring(root, encoding="unicode")


@dataclass
class SceneConfig:
    """Everything that dresses the world for one clip (object poses excluded: the task sets those)."""

    kitchen: str
    layout: str
    textures: str
    lighting: str
    object_colors: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    cabinet_color: tuple[float, float, float] = CABINET_COLORS[0]
    skin_tone: int = 0
    sleeve_color: int = 0

    @classmethod
    def sample(cls, rng: np.random.Generator, kitchen: str, lighting: str) -> SceneConfig:
        k = KITCHENS[kitchen]
        colors = {n: OBJECT_PALETTE[n][rng.integers(len(OBJECT_PALETTE[n]))] for n in OBJECTS}
        return cls(
            kitchen=kitchen,
            layout=k.layout,
            textures=k.textures,
            lighting=lighting,
            object_colors=colors,
            cabinet_color=CABINET_COLORS[rng.integers(len(CABINET_COLORS))],
            skin_tone=int(rng.integers(len(hand_mod.SKIN_TONES))),
            sleeve_color=int(rng.integers(len(hand_mod.SLEEVE_COLORS))),
        )


class World:
    """The compiled world plus name lookups; ``configure`` dresses it for one clip."""

    def __init__(self):
        import mujoco

        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(build_world_xml())
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.hand = hand_mod.HandRig(m)
        from h2r_bench.envs.robot import PandaRig

        self.panda = PandaRig(m)
        self._name = lambda kind, n: mujoco.mj_name2id(m, kind, n)
        geom, body, mat = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_MATERIAL
        self.geom_id = lambda n: self._name(geom, n)
        self.body_id = lambda n: self._name(body, n)
        self.mat_id = lambda n: self._name(mat, n)
        self.object_body = {n: self.body_id(n) for n in OBJECTS}
        self.object_qpos = {n: int(m.jnt_qposadr[m.body_jntadr[self.object_body[n]]]) for n in OBJECTS}
        self.object_dof = {n: int(m.jnt_dofadr[m.body_jntadr[self.object_body[n]]]) for n in OBJECTS}
        self.object_geoms = {n: np.flatnonzero(m.geom_bodyid == self.object_body[n]) for n in OBJECTS}
        self.labels = self._label_and_group_geoms()

    def _label_and_group_geoms(self) -> np.ndarray:
        """Per geom: scene / hand / robot label; robot geoms go to their own groups."""
        m = self.model
        robot_root = self.body_id("robot0_base")
        labels = np.full(m.ngeom, LABEL_SCENE, dtype=np.uint8)
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            while b != 0 and b != robot_root:
                b = int(m.body_parentid[b])
            if b == robot_root:
                labels[g] = LABEL_ROBOT
                visual = m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
                m.geom_group[g] = GROUP_ROBOT if visual else GROUP_HIDDEN
        labels[self.geom_id("robot_pedestal")] = LABEL_ROBOT
        m.geom_group[self.geom_id("robot_pedestal")] = GROUP_ROBOT
        labels[self.hand.geom_ids] = LABEL_HAND
        return labels

    def configure(self, cfg: SceneConfig) -> None:
        """Dress the world for one clip: textures, layout (walls, props), lighting, colours."""
        m = self.model
        textures, layout, light = TEXTURE_SETS[cfg.textures], LAYOUTS[cfg.layout], LIGHTINGS[cfg.lighting]
        m.geom_matid[self.geom_id("counter_top")] = self.mat_id(f"mat_counter_{textures.counter.key}")
        m.geom_matid[self.geom_id("floor")] = self.mat_id(f"mat_floor_{textures.floor.key}")
        for wall, *_ in _WALLS:
            m.geom_matid[self.geom_id(wall)] = self.mat_id(f"mat_wall_{textures.wall.key}")
        m.geom_pos[self.geom_id("wall_back")] = (layout.wall_x, 0.0, 1.6)
        m.geom_pos[self.geom_id("wall_left")] = (0.0, 1.25 if layout.side_wall == 1 else 2.2, 1.6)
        m.geom_pos[self.geom_id("wall_right")] = (0.0, -1.25 if layout.side_wall == -1 else -2.2, 1.6)
        used: dict[str, int] = {}
        for name in DECOR:
            for suffix in ("", "_neck"):
                m.geom_pos[self.geom_id(name + suffix)] = (0.0, 0.0, -10.0)
        for kind, x, y in layout.decor:
            index = used.get(kind, 0)
            used[kind] = index + 1
            name = f"{kind}{index}"
            self._place_decor(name, kind, x, y)
        lights = (("key", light.key_dir, light.key_rgb), ("fill", light.fill_dir, light.fill_rgb))
        for name, direction, rgb in lights:
            lid = self._name(self.mj.mjtObj.mjOBJ_LIGHT, name)
            d = np.asarray(direction, dtype=np.float64)
            m.light_dir[lid] = d / np.linalg.norm(d)
            m.light_diffuse[lid] = rgb
            m.light_specular[lid] = np.asarray(rgb) * 0.3
            m.light_ambient[lid] = (0.0, 0.0, 0.0)
        m.vis.headlight.ambient[:] = light.ambient
        m.vis.headlight.diffuse[:] = light.headlight
        for n in OBJECTS:
            m.mat_rgba[self.mat_id(f"mat_{n}"), :3] = cfg.object_colors.get(n, OBJECT_PALETTE[n][0])
        m.mat_rgba[self.mat_id("mat_cup_inner"), :3] = np.asarray(m.mat_rgba[self.mat_id("mat_cup"), :3]) * 0.55
        m.mat_rgba[self.mat_id("mat_plate_rim"), :3] = np.asarray(m.mat_rgba[self.mat_id("mat_plate"), :3]) * 0.93
        m.mat_rgba[self.mat_id("mat_box_tape"), :3] = (0.82, 0.75, 0.55)
        m.mat_rgba[self.mat_id("mat_cabinet"), :3] = cfg.cabinet_color
        m.mat_rgba[self.mat_id("mat_pedestal"), :3] = (0.18, 0.18, 0.2)
        m.mat_rgba[self.mat_id("mat_decor_glass"), :] = (0.25, 0.45, 0.3, 1.0)
        m.mat_rgba[self.mat_id("mat_decor_jar"), :3] = (0.85, 0.6, 0.25)
        m.mat_rgba[self.mat_id("mat_decor_lid"), :3] = (0.3, 0.3, 0.32)
        m.mat_rgba[self.mat_id("mat_decor_board"), :3] = (0.7, 0.52, 0.33)
        self.hand.set_colors(m, hand_mod.SKIN_TONES[cfg.skin_tone], hand_mod.SLEEVE_COLORS[cfg.sleeve_color])

    def _place_decor(self, name: str, kind: str, x: float, y: float) -> None:
        m, t = self.model, COUNTER_TOP
        main, neck = self.geom_id(name), self.geom_id(name + "_neck")
        half_h = float(m.geom_size[main][1] if kind != "board" else m.geom_size[main][2])
        m.geom_pos[main] = (x, y, t + half_h)
        if kind == "bottle":
            m.geom_pos[neck] = (x, y, t + 2 * half_h + 0.03)
        elif kind == "jar":
            m.geom_pos[neck] = (x, y, t + 2 * half_h)

    def object_pose(self, name: str) -> np.ndarray:
        """(7,) position + quaternion (w, x, y, z) of an object from ``data.qpos``."""
        a = self.object_qpos[name]
        return self.data.qpos[a : a + 7].copy()

    def set_object_pose(self, name: str, pose: np.ndarray) -> None:
        a = self.object_qpos[name]
        self.data.qpos[a : a + 7] = pose
        d = self.object_dof[name]
        self.data.qvel[d : d + 6] = 0.0


_WORLD: World | None = None


def get_world() -> World:
    """The process-wide world (compiled on first use)."""
    global _WORLD
    if _WORLD is None:
        _WORLD = World()
    return _WORLD
