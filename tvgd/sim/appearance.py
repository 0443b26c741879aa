"""Randomised looks for simulated scenes: textures, lights, a room around the table, distractors,
camera pose jitter and exposure.

A network trained on flat-coloured objects under one light learns the flat colours. Randomising
everything that does not decide whether a grasp holds (domain randomisation, Tobin et al. 2017)
makes it learn shape instead. Nothing here changes the physics: textures and lights are drawn,
the room and the distractors (flat things lying on the table: paper, tape, a coaster) are
visual-only geoms that nothing collides with, so every grasp outcome is the same with or without
them. Tables, floors, walls and raised clutter at the view's edge can also wear the wood, paper,
cloth and cardboard images of ``tvgd.sim.textures`` (``procedural_textures``, ``border_distractors``).

Everything is drawn from the scene's generator and written to the dataset's ``meta/`` files.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .camera import mjcf_numbers as _fmt
from .textures import PATTERNS, png_bytes, texture_image
from ..errors import SettingsError

BUILTINS = ("flat", "checker", "gradient")
MARKS = ("none", "random", "edge", "cross")


@dataclass(frozen=True)
class Texture:
    """A MuJoCo procedural texture: ``builtin`` pattern of two colours, optional marks (``random``
    speckles a fraction ``random`` of the texels), repeated ``repeat`` times per metre on planes.
    A ``pattern`` (one of ``textures.PATTERNS``) replaces the builtin by that image of ``rgb1`` and
    ``rgb2`` made from ``seed`` at feature size ``scale`` (the marks then do not apply); the image
    is made again whenever it is needed, never stored."""

    builtin: str = "flat"
    rgb1: tuple = (0.5, 0.5, 0.5)
    rgb2: tuple = (0.5, 0.5, 0.5)
    mark: str = "none"
    random: float = 0.0
    markrgb: tuple = (0.0, 0.0, 0.0)
    repeat: float = 4.0
    specular: float = 0.2             # MuJoCo material: strength and sharpness of highlights
    shininess: float = 0.5
    pattern: str = ""                 # "" = the builtin
    seed: int = 0
    scale: float = 1.0

    def __post_init__(self):
        if self.builtin not in BUILTINS or self.mark not in MARKS:
            raise SettingsError(f"texture builtin must be one of {BUILTINS} and mark one of {MARKS}, got "
                                f"{self.builtin!r} and {self.mark!r}")
        if self.pattern not in ("", *PATTERNS) or not self.scale > 0:
            raise SettingsError(f"texture pattern must be '' (the builtin) or one of {PATTERNS} and scale positive, "
                                f"got {self.pattern!r} and {self.scale}")

    def image(self) -> np.ndarray:
        """The pattern's RGB image (256 x 256 uint8)."""
        return texture_image(self.pattern, self.seed, self.rgb1, self.rgb2, self.scale)

    def mjcf(self, name: str, kind: str, size: float = 1.0) -> str:
        """``<texture>`` and ``<material>`` named ``name``; ``kind`` is ``2d`` (planes, tables) or
        ``cube`` (objects). ``size``: the geom's extent in metres, for the repeat count."""
        if self.pattern:
            # the PNG comes with the model's assets (Appearance.texture_files); a cube texture of one
            # image shows it on each of the six faces
            texture = f'<texture name="{name}_tex" type="{kind}" file="{name}_tex.png"/>'
        else:
            texture = (f'<texture name="{name}_tex" type="{kind}" builtin="{self.builtin}" rgb1="{_fmt(self.rgb1)}" '
                       f'rgb2="{_fmt(self.rgb2)}" mark="{self.mark}" random="{self.random:.3g}" '
                       f'markrgb="{_fmt(self.markrgb)}" width="128" height="128"/>')
        reps = max(1.0, self.repeat * size)
        repeat = f' texrepeat="{reps:.3g} {reps:.3g}"' if kind == "2d" else ""
        return texture + (f'<material name="{name}" texture="{name}_tex"{repeat} rgba="1 1 1 1" '
                          f'specular="{self.specular:.3g}" shininess="{self.shininess:.3g}"/>')


@dataclass(frozen=True)
class Light:
    """A directional light beside the scene's key light."""

    direction: tuple
    diffuse: tuple


@dataclass(frozen=True)
class Distractor:
    """A visual-only thing on the table (half-sizes x, y and thickness, m; a cylinder's radius is
    x): flat ones among the objects, raised ones (border clutter) at the view's edge. ``texture``:
    a patterned ``Texture`` to wear instead of ``rgba``, or None."""

    shape: str
    size: tuple
    xy: tuple
    yaw: float
    rgba: tuple
    texture: object = None


@dataclass(frozen=True)
class Appearance:
    """How one scene looks beyond its objects' own colours."""

    table: Texture
    table_half: float                 # the table's visible half-size, m
    floor: Texture                    # the room's floor, 0.75 m below the table top
    backdrop: Texture                 # a wall behind the table
    backdrop_distance: float          # from the table centre, m, on the camera's far side
    objects: tuple                    # a Texture or None (the object's own colour) per object
    lights: tuple = ()
    distractors: tuple = ()
    shadows: bool = True
    border: tuple = ()                # raised visual-only clutter (Distractors) near the edge of the view

    def __post_init__(self):
        if self.table_half < 0.3:
            raise SettingsError(f"table_half must be at least the bench table's 0.3 m, got {self.table_half}")

    def _materials(self):
        """(material name, Texture, texture type, extent in m) of every textured surface."""
        out = [("table_mat", self.table, "2d", 2 * self.table_half), ("floor_mat", self.floor, "2d", 6.0),
               ("backdrop_mat", self.backdrop, "2d", 6.0)]
        out += [(f"obj{i}_mat", t, "cube", 1.0) for i, t in enumerate(self.objects) if t is not None]
        out += [(f"border{k}_mat", d.texture, "2d", 2 * max(d.size[:2])) for k, d in enumerate(self.border)
                if d.texture is not None]
        return out

    def texture_files(self) -> dict[str, bytes]:
        """The PNG files of the patterned textures, by the file names ``mjcf`` gives them (for
        ``mujoco.MjSpec.from_string(..., assets=...)``)."""
        return {f"{name}_tex.png": png_bytes(t.image()) for name, t, _, _ in self._materials() if t.pattern}

    def mjcf(self, backdrop_yaw: float) -> tuple[str, str]:
        """(assets, world geoms and lights). The table's material is ``table_mat``; an object's is
        ``obj{i}_mat``. ``backdrop_yaw``: the direction (radians, from +y) the camera looks in.
        Patterned textures name PNG files: compile with ``texture_files()`` as the assets."""
        assets = [t.mjcf(name, kind, size) for name, t, kind, size in self._materials()]
        visual = 'contype="0" conaffinity="0" group="1"'
        d = self.backdrop_distance
        wall_pos = (-np.sin(backdrop_yaw) * d, np.cos(backdrop_yaw) * d, 0.0)
        # a plane's normal is its frame's +z: turn it to face the table
        wall_euler = (np.pi / 2, 0.0, backdrop_yaw)
        body = [f'<geom name="floor" type="plane" pos="0 0 -0.75" size="3 3 0.1" material="floor_mat" {visual}/>',
                f'<geom name="backdrop" type="plane" pos="{_fmt(wall_pos)}" euler="{_fmt(wall_euler)}" size="3 3 0.1" '
                f'material="backdrop_mat" {visual}/>']
        things = [(f"distractor{k}", d) for k, d in enumerate(self.distractors)]
        things += [(f"border{k}", d) for k, d in enumerate(self.border)]
        for name, dis in things:
            hx, hy, ht = dis.size
            size = f"{hx:.4g} {ht:.4g}" if dis.shape == "cylinder" else _fmt(dis.size)
            look = f'material="{name}_mat"' if dis.texture is not None else f'rgba="{_fmt(dis.rgba)}"'
            body.append(f'<geom name="{name}" type="{dis.shape}" pos="{_fmt((*dis.xy, ht))}" '
                        f'euler="0 0 {dis.yaw:.4g}" size="{size}" {look} {visual}/>')
        for k, light in enumerate(self.lights):
            direction = np.asarray(light.direction, dtype=float)
            body.append(f'<light name="extra{k}" pos="{_fmt(-direction * 1.2)}" dir="{_fmt(direction)}" directional="true" '
                        f'diffuse="{_fmt(light.diffuse)}" castshadow="false"/>')
        return "".join(assets), "\n    ".join(body)


@dataclass(frozen=True)
class AppearanceRandomisation:
    """How widely looks are drawn. ``enabled=False`` keeps the plain look (flat colours, one light)."""

    enabled: bool = False
    textured_objects: float = 0.5     # share of objects with a texture instead of their flat colour
    extra_lights: tuple = (0, 2)
    distractors: tuple = (0, 3)
    tilt_jitter: float = 3.0          # camera pose jitter: degrees of tilt, azimuth and roll,
    azimuth_jitter: float = 8.0       # a share of the height and metres of the aimed-at point
    roll_jitter: float = 5.0
    height_jitter: float = 0.05
    target_jitter: float = 0.02
    exposure: tuple = (0.75, 1.25)    # per-image gain; each channel is also scaled by 0.9-1.1 (white balance)
    rgb_noise: float = 0.015          # std of the sensor's pixel noise, as a share of full scale
    procedural_textures: float = 0.0  # share of tables, floors and walls wearing wood, paper, cloth or cardboard
    border_distractors: tuple = (0, 0)  # [lo, hi] raised clutter (2-8 cm, 1-6 cm tall) near the view's edge,
    border_ring: tuple = (0.2, 0.35)  # in this ring (m from the table centre): see random_appearance

    def __post_init__(self):
        lo, hi = self.exposure
        checks = [0 <= self.textured_objects <= 1, 0 <= self.extra_lights[0] <= self.extra_lights[1] <= 4,
                  0 <= self.distractors[0] <= self.distractors[1] <= 8, 0 < lo <= hi, self.rgb_noise >= 0,
                  min(self.tilt_jitter, self.azimuth_jitter, self.roll_jitter, self.height_jitter,
                      self.target_jitter) >= 0, 0 <= self.procedural_textures <= 1,
                  0 <= self.border_distractors[0] <= self.border_distractors[1] <= 12,
                  0 < self.border_ring[0] <= self.border_ring[1] <= 1.3]
        if not all(checks):
            raise SettingsError("appearance: textured_objects and procedural_textures must be in [0, 1], extra_lights "
                                "[lo, hi] within 0-4, distractors [lo, hi] within 0-8, border_distractors [lo, hi] "
                                "within 0-12, border_ring 0 < lo <= hi <= 1.3 m (on the table), exposure "
                                f"0 < lo <= hi, rgb_noise and the jitters 0 or more; got {dataclasses.asdict(self)}")


def _colour(rng) -> tuple:
    return tuple(float(v) for v in rng.uniform(0, 1, 3))


def _near(rng, rgb, spread: float) -> tuple:
    return tuple(float(v) for v in np.clip(np.asarray(rgb) + rng.normal(0, spread, 3), 0, 1))


def random_texture(rng: np.random.Generator, base=None) -> Texture:
    """A random procedural texture; around colour ``base`` when given (an object keeps its hue)."""
    rgb1 = _colour(rng) if base is None else _near(rng, base[:3], 0.08)
    rgb2 = _near(rng, rgb1, 0.25) if rng.random() < 0.7 else _colour(rng)
    mark = str(rng.choice(["none", "random", "random", "edge"]))
    return Texture(builtin=str(rng.choice(BUILTINS)), rgb1=rgb1, rgb2=rgb2, mark=mark,
                   random=float(rng.uniform(0.02, 0.3)), markrgb=_colour(rng), repeat=float(rng.uniform(1, 20)))


def random_table(rng: np.random.Generator) -> Texture:
    """Tables are often plain and light (Cornell's is a white board): a third are near-white."""
    if rng.random() < 1 / 3:
        white = _near(rng, (0.9, 0.9, 0.88), 0.04)
        return Texture("flat", white, white, mark="random", random=float(rng.uniform(0, 0.05)),
                       markrgb=_near(rng, white, 0.1))
    return random_texture(rng)


# the natural colours of each pattern (light, dark): wood from pale birch to walnut, paper white to
# light grey, cardboard's browns; cloth is dyed any colour
_WOODS = ((0.85, 0.72, 0.55), (0.76, 0.58, 0.40), (0.62, 0.42, 0.26), (0.45, 0.30, 0.19))


def random_pattern(rng: np.random.Generator, pattern: str | None = None, repeat=(2.0, 7.0)) -> Texture:
    """A random wood, paper, cloth or cardboard ``Texture`` (``pattern`` when given) in its natural
    colours; ``repeat``: the range of tiles per metre (a 256 px tile then spans 0.14-0.5 m; the
    images tile without seams)."""
    pattern = str(rng.choice(PATTERNS)) if pattern is None else pattern
    if pattern == "wood":
        rgb1 = _near(rng, _WOODS[int(rng.integers(len(_WOODS)))], 0.04)
        rgb2 = tuple(float(v) for v in np.asarray(rgb1) * rng.uniform(0.55, 0.8))     # the late wood, darker
    elif pattern == "paper":
        # no whiter: the key, head and extra lights add up to 1.1-1.6, and a whiter sheet renders blank 255
        rgb1 = _near(rng, (float(rng.uniform(0.5, 0.8)),) * 3, 0.02)
        rgb2 = tuple(float(v) for v in np.asarray(rgb1) * rng.uniform(0.88, 0.97))
    elif pattern == "cloth":                      # warp and weft: mostly one dye, sometimes two
        rgb1 = _colour(rng)
        rgb2 = _near(rng, rgb1, 0.1) if rng.random() < 0.6 else _colour(rng)
    else:
        rgb1 = _near(rng, (0.68, 0.52, 0.34), 0.05)
        rgb2 = tuple(float(v) for v in np.asarray(rgb1) * rng.uniform(0.7, 0.85))
    specular = float(rng.uniform(0.1, 0.4) if pattern == "wood" else rng.uniform(0.0, 0.1))   # varnish; matte fibres
    return Texture(rgb1=rgb1, rgb2=rgb2, repeat=float(rng.uniform(*repeat)), specular=specular, pattern=pattern,
                   seed=int(rng.integers(2 ** 31)), scale=float(rng.uniform(0.6, 1.8)))


def random_appearance(rng: np.random.Generator, placed_objects, r: AppearanceRandomisation,
                      view: float = 0.25) -> Appearance:
    """A look for the scene of ``placed_objects`` (``PlacedObject``s); distractors lie within
    ``view`` m of the table centre, clear of the objects.

    Border clutter stands in ``r.border_ring``. The default ring, 0.2-0.35 m from the centre,
    is the border of a 300 px crop around the objects under the Cornell camera (whose full
    640 x 480 image sees +-0.6 m across, so the ring is its middle third) and the edge of the
    Jacquard camera's +-0.35 m view; the bench camera sees only +-0.2 m."""
    objects = tuple(_object_texture(rng, p.obj, r) for p in placed_objects)
    lights = tuple(Light(direction=tuple(float(v) for v in _light_direction(rng)),
                         diffuse=tuple(float(v) for v in rng.uniform(0.1, 0.4) * rng.uniform(0.7, 1.0, 3)))
                   for _ in range(int(rng.integers(r.extra_lights[0], r.extra_lights[1] + 1))))
    distractors = []
    circles = [(np.asarray(p.xy), float(np.hypot(*p.obj.half_extents[:2])) + 0.01) for p in placed_objects]
    for _ in range(int(rng.integers(r.distractors[0], r.distractors[1] + 1))):
        size = (float(rng.uniform(0.01, 0.05)), float(rng.uniform(0.01, 0.05)), float(rng.uniform(0.0005, 0.002)))
        for _ in range(50):
            xy = rng.uniform(-view, view, 2)
            if all(np.linalg.norm(xy - c) > rc + np.hypot(*size[:2]) for c, rc in circles):
                shape = str(rng.choice(["box", "cylinder"]))
                distractors.append(Distractor(shape, size, tuple(float(v) for v in xy), float(rng.uniform(-np.pi, np.pi)),
                                              (*_colour(rng), 1.0)))
                circles.append((xy, float(np.hypot(*size[:2]))))
                break
    # the table fills an oblique camera's crops around the objects, as Cornell's board does: a 300 px
    # crop under the Cornell camera, every jitter at its extreme and the object 0.11 m off centre,
    # meets the table at most 1.33 m from its centre; the far edge and the wall may show in the whole image
    table_half = float(rng.uniform(1.35, 1.8))
    table, floor, backdrop = random_table(rng), random_texture(rng), random_texture(rng)
    backdrop_distance = table_half + float(rng.uniform(0.0, 0.6))
    shadows = bool(rng.random() < 0.7)
    # the later settings draw after all of the above and only when set, so that with their defaults
    # every scene's look (and every existing dataset) stays what it was
    if r.procedural_textures > 0:
        table, floor, backdrop = (random_pattern(rng) if rng.random() < r.procedural_textures else t
                                  for t in (table, floor, backdrop))
    border = _border_clutter(rng, r, circles[:len(placed_objects)]) if r.border_distractors[1] > 0 else ()
    return Appearance(table=table, table_half=table_half, floor=floor, backdrop=backdrop,
                      backdrop_distance=backdrop_distance, objects=objects, lights=lights,
                      distractors=tuple(distractors), shadows=shadows, border=border)


def _border_clutter(rng, r: AppearanceRandomisation, circles) -> tuple:
    """Raised visual-only boxes and cylinders (2-8 cm across, 1-6 cm tall) in ``r.border_ring``,
    clear of the objects' ``circles`` (centre, radius) by their height as well: seen from 40-50
    degrees above the table, a thing hides about its height of what stands behind it."""
    out = []
    for _ in range(int(rng.integers(r.border_distractors[0], r.border_distractors[1] + 1))):
        size = (*(float(v) for v in rng.uniform(0.01, 0.04, 2)), float(rng.uniform(0.005, 0.03)))
        reach = float(np.hypot(*size[:2])) + 2 * size[2]
        for _ in range(50):
            radius, angle = rng.uniform(*r.border_ring), rng.uniform(-np.pi, np.pi)
            xy = radius * np.array([np.cos(angle), np.sin(angle)])
            if all(np.linalg.norm(xy - c) > rc + reach for c, rc in circles):
                texture = random_pattern(rng, repeat=(5.0, 15.0)) if rng.random() < 0.5 else None
                out.append(Distractor(str(rng.choice(["box", "cylinder"])), size, tuple(float(v) for v in xy),
                                      float(rng.uniform(-np.pi, np.pi)), (*_colour(rng), 1.0), texture))
                break
    return tuple(out)


def _object_texture(rng, obj, r: AppearanceRandomisation):
    """A material family's object always wears its family's texture class (what it is made of
    shows); any other object a random texture around its colour, or (None) its flat colour."""
    from .families import FAMILIES
    if obj.material in FAMILIES:
        return FAMILIES[obj.material].look.texture_for(rng, obj.rgba)
    if not obj.transparent and rng.random() < r.textured_objects:
        return random_texture(rng, obj.rgba)
    return None


def _light_direction(rng) -> np.ndarray:
    tilt, azimuth = rng.uniform(0, 1.0), rng.uniform(-np.pi, np.pi)
    return np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt)])


def jitter_camera(rng: np.random.Generator, camera, r: AppearanceRandomisation):
    """The camera moved a little (a real camera is never mounted twice the same way)."""
    return dataclasses.replace(
        camera, tilt=float(np.clip(camera.tilt + rng.uniform(-1, 1) * r.tilt_jitter, 0, 79)),
        azimuth=float(camera.azimuth + rng.uniform(-1, 1) * r.azimuth_jitter),
        roll=float(camera.roll + rng.uniform(-1, 1) * r.roll_jitter),
        height=float(camera.height * (1 + rng.uniform(-1, 1) * r.height_jitter)),
        target=tuple(float(v) for v in np.asarray(camera.target) + rng.uniform(-1, 1, 2) * r.target_jitter))


def draw_exposure(rng: np.random.Generator, r: AppearanceRandomisation) -> dict:
    """Gain, white balance and noise of one exposure, for ``expose`` (and for the meta file)."""
    return {"gain": float(rng.uniform(*r.exposure)), "white_balance": [float(v) for v in rng.uniform(0.9, 1.1, 3)],
            "noise": r.rgb_noise, "noise_seed": int(rng.integers(2 ** 31))}


def expose(rgb: np.ndarray, exposure: dict) -> np.ndarray:
    """``rgb`` (uint8) as a camera with this exposure records it."""
    gains = exposure["gain"] * np.asarray(exposure["white_balance"])
    noise = np.random.default_rng(exposure["noise_seed"]).normal(0, exposure["noise"] * 255, rgb.shape)
    return np.clip(rgb * gains + noise, 0, 255).round().astype(np.uint8)
