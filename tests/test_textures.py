"""The procedural wood, paper, cloth and cardboard textures, and the looks that use them: patterned
tables, floors and walls, and raised clutter at the view's edge."""

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from tvgd.errors import SettingsError
from tvgd.sim.appearance import AppearanceRandomisation, Texture, random_appearance
from tvgd.sim.bench import Bench, BenchConfig, CameraConfig, PlacedObject, Scene, yaw_quat
from tvgd.sim.episodes import WorldGrasp, run_grasp
from tvgd.sim.objects import SimObject
from tvgd.sim.render import SceneRenderer
from tvgd.sim.textures import PATTERNS, texture_image

COLOURS = {"wood": ((0.76, 0.58, 0.40), (0.50, 0.36, 0.24)), "paper": ((0.93, 0.92, 0.90), (0.86, 0.85, 0.83)),
           "cloth": ((0.25, 0.35, 0.65), (0.30, 0.38, 0.62)), "cardboard": ((0.68, 0.52, 0.34), (0.52, 0.40, 0.26))}
BOX = SimObject("box", (0.03, 0.02, 0.015), mass=0.1, friction=0.8, rgba=(0.8, 0.2, 0.2, 1))
CAN = SimObject("cylinder", (0.02, 0.04), mass=0.1, friction=0.8, rgba=(0.2, 0.6, 0.2, 1))
OBJECTS = (PlacedObject(BOX, (0.05, 0.0), tuple(yaw_quat(0.3))), PlacedObject(CAN, (-0.06, 0.04), tuple(yaw_quat(0.0))))


def grey(pattern, seed=1, scale=1.0):
    return texture_image(pattern, seed, *COLOURS[pattern], scale).astype(float).mean(axis=2)


def test_each_pattern_is_made_from_its_seed_and_tiles():
    for pattern in PATTERNS:
        image = texture_image(pattern, 3, *COLOURS[pattern], 1.2)
        assert image.shape == (256, 256, 3) and image.dtype == np.uint8
        np.testing.assert_array_equal(image, texture_image(pattern, 3, *COLOURS[pattern], 1.2))
        assert np.abs(image.astype(int) - texture_image(pattern, 4, *COLOURS[pattern], 1.2)).mean() > 1
        # the wrap-around seam steps no more than neighbouring rows and columns inside do
        g = image.astype(float).mean(axis=2)
        for axis in (0, 1):
            inside = np.abs(np.diff(g, axis=axis)).mean()
            seam = np.abs(g.take(0, axis) - g.take(-1, axis)).mean()
            assert seam < 1.5 * inside + 0.5, (pattern, axis, seam, inside)


def test_each_pattern_is_what_it_says():
    def gradient_energy(g):                                     # (across rows, across columns), periodic
        return (np.square(np.roll(g, -1, 0) - g).sum(), np.square(np.roll(g, -1, 1) - g).sum())

    def peak_ratio(g):          # the strongest fine-scale frequency (8+ periods an image) against the typical one
        spectrum = np.abs(np.fft.rfft2(g - g.mean()))
        fy, fx = np.meshgrid(np.fft.fftfreq(256) * 256, np.fft.rfftfreq(256) * 256, indexing="ij")
        spectrum = spectrum[np.hypot(fy, fx) >= 8]
        return spectrum.max() / np.median(spectrum)

    wood, paper, cloth, cardboard = (grey(p) for p in PATTERNS)
    # wood: rings and grain run along x, so the image changes far more down its rows than along them
    across, along = gradient_energy(wood)
    assert across > 3 * along
    # paper: light and low-contrast, evenly so in every direction
    assert paper.mean() > 200 and paper.std() / paper.mean() < 0.03 < wood.std() / wood.mean()
    across, along = gradient_energy(paper)
    assert 0.5 < across / along < 2
    # cloth: threads at one pitch, a sharp peak in the spectrum that no other pattern has
    assert peak_ratio(cloth) > 500 and peak_ratio(cloth) > 4 * max(peak_ratio(g) for g in (wood, paper, cardboard))
    # cardboard: the flutes are a peak in the rows' profile; speckle is a few dark dots
    profile = np.abs(np.fft.rfft(cardboard.mean(axis=1) - cardboard.mean()))
    assert profile.max() > 5 * np.median(profile) and 3 <= profile.argmax() <= 40
    dark = cardboard < 0.75 * np.median(cardboard)
    assert 0.0005 < dark.mean() < 0.03
    # scale is the size of the features: coarser rings, fewer of them
    assert gradient_energy(grey("wood", scale=2.0))[0] < 0.7 * gradient_energy(wood)[0]


def test_patterned_textures_and_the_new_settings_are_checked():
    with pytest.raises(SettingsError, match=r"wood.*'marble'"):
        Texture(pattern="marble")
    with pytest.raises(SettingsError, match="pattern"):
        texture_image("marble", 0, (1, 1, 1), (0, 0, 0))
    for bad in ({"procedural_textures": 1.5}, {"border_distractors": (3, 1)}, {"border_distractors": (0, 20)},
                {"border_ring": (0.3, 0.2)}):
        with pytest.raises(SettingsError, match="appearance"):
            AppearanceRandomisation(**bad)


def _old_fields_digest(look) -> str:
    """A digest of everything an Appearance held before the procedural textures (rounded: the
    same on every machine)."""
    kept = {"builtin", "rgb1", "rgb2", "mark", "random", "markrgb", "repeat", "specular", "shininess", "direction",
            "diffuse", "shape", "size", "xy", "yaw", "rgba"}

    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if k in kept}
        if isinstance(d, (list, tuple)):
            return [strip(v) for v in d]
        return round(d, 9) if isinstance(d, float) else d

    d = dataclasses.asdict(look)
    fields = ("table", "floor", "backdrop", "objects", "lights", "distractors", "table_half", "backdrop_distance",
              "shadows")
    return hashlib.sha256(json.dumps({k: strip(d[k]) for k in fields}, sort_keys=True).encode()).hexdigest()[:16]


def test_the_default_settings_draw_the_looks_they_drew_before():
    r = AppearanceRandomisation(enabled=True, distractors=(2, 4), extra_lights=(1, 2))
    explicit = dataclasses.replace(r, procedural_textures=0.0, border_distractors=(0, 0))
    # digests of the looks the code before the procedural textures drew for these seeds
    for seed, before in ((0, "91100c491b216f39"), (7, "61c4c1470cc63747")):
        rng, rng_explicit = np.random.default_rng(seed), np.random.default_rng(seed)
        look = random_appearance(rng, OBJECTS, r)
        assert look == random_appearance(rng_explicit, OBJECTS, explicit)
        assert rng.random() == rng_explicit.random()                       # and the generator is where it was
        assert _old_fields_digest(look) == before
        textures = (look.table, look.floor, look.backdrop, *(t for t in look.objects if t is not None))
        assert not any(t.pattern for t in textures) and look.border == () and look.texture_files() == {}


def _patterned_look(seed=2):
    r = AppearanceRandomisation(enabled=True, distractors=(0, 0), procedural_textures=1.0, border_distractors=(6, 6))
    look = random_appearance(np.random.default_rng(seed), OBJECTS, r)
    # an object in a patterned cube texture too: one image on each of its six faces
    return dataclasses.replace(look, objects=(Texture(pattern="cloth", rgb1=(0.8, 0.3, 0.2), rgb2=(0.7, 0.3, 0.2),
                                                      seed=5), None))


def test_a_patterned_scene_compiles_with_its_images_and_renders():
    look = _patterned_look()
    assert all(t.pattern in PATTERNS for t in (look.table, look.floor, look.backdrop)) and len(look.border) == 6
    files = look.texture_files()
    assert {"table_mat_tex.png", "floor_mat_tex.png", "backdrop_mat_tex.png", "obj0_mat_tex.png"} <= set(files)
    assert look == _patterned_look() and files == _patterned_look().texture_files()        # all from the seeds
    json.dumps(dataclasses.asdict(look))                                                    # the meta file's
    camera = CameraConfig(height=0.71, fovy=45.0, image_size=(96, 128), tilt=50.0)
    plain = Scene(OBJECTS)
    styled = dataclasses.replace(plain, appearance=look)
    bench = Bench(styled, BenchConfig(camera=camera, mesh_sdf=False))
    m = bench.model
    table_tex = m.mat_texid[m.material("table_mat").id, 1]                              # mjTEXROLE_RGB
    size = (m.tex_height[table_tex], m.tex_width[table_tex], m.tex_nchannel[table_tex])
    stored = m.tex_data[m.tex_adr[table_tex]:m.tex_adr[table_tex] + np.prod(size)].reshape(size)
    image = look.table.image()
    np.testing.assert_array_equal(stored, image)
    with SceneRenderer(camera.image_size) as renderer:
        rgb, _ = renderer.render(bench)
        if renderer.name == "raycast":
            pytest.skip("no OpenGL here: the ray-cast fallback draws flat colours, not textures")
        flat, _ = renderer.render(Bench(dataclasses.replace(plain, appearance=dataclasses.replace(
            look, table=Texture(), floor=Texture(), backdrop=Texture(), border=())), BenchConfig(camera=camera, mesh_sdf=False)))
    assert np.abs(rgb.astype(int) - flat.astype(int)).mean() > 5
    # the table's wood shows: the lower third of the image (the near table) is far from flat
    assert look.table.pattern == "wood" and rgb[64:].std(axis=(0, 1)).min() > 3 * flat[64:].std(axis=(0, 1)).max()


def test_border_clutter_stands_at_the_edge_is_visual_only_and_changes_no_grasp():
    look = _patterned_look()
    r = AppearanceRandomisation()
    for k, dis in enumerate(look.border):
        radius = np.hypot(*dis.xy)
        assert r.border_ring[0] <= radius <= r.border_ring[1]
        assert 0.01 <= dis.size[0] <= 0.04 and 0.005 <= dis.size[2] <= 0.03                # 2-8 cm, 1-6 cm tall
        for p in OBJECTS:                                                                    # clear of the objects
            assert np.linalg.norm(np.subtract(dis.xy, p.xy)) > np.hypot(*p.obj.half_extents[:2])
    assert any(d.texture is not None for d in look.border) and any(d.texture is None for d in look.border)
    plain = Scene(OBJECTS[:1])
    cluttered = dataclasses.replace(plain, appearance=dataclasses.replace(look, objects=(None,)))
    results = []
    for scene in (plain, cluttered):
        bench = Bench(scene, BenchConfig(mesh_sdf=False))
        if scene is cluttered:
            m = bench.model
            ids = [m.geom(f"border{k}").id for k in range(len(look.border))]
            assert (m.geom_contype[ids] == 0).all() and (m.geom_conaffinity[ids] == 0).all()
            assert (m.geom_group[ids] == 1).all()          # the group the grasp planner's rays leave out
        results.append(run_grasp(bench, WorldGrasp(0.05, 0.0, 0.012, 0.3, 0.08), force=10.0, object_index=0,
                                 record=False))
    assert results[0].outcome == results[1].outcome == "held"
    np.testing.assert_allclose(results[0].grip_force, results[1].grip_force)
