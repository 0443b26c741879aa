"""ContactArea on synthetic presses, both image orientations, and the real DIGIT samples."""

import cv2
import numpy as np
import pytest

from tvgd.tactile import optical_tactile_image
from tvgd.tactile.contact import ContactArea, NoContact, delta_p
from tvgd.tactile.optical import GEL_COMPLIANCE, GEL_MAX_INDENTATION, background_image, gel_indentation
from tvgd.io.digit_presses import load_labelled_presses
from tvgd.tactile.contact import area_ratio, iou_with_circle


def base_image(size=(320, 240)):
    return (background_image(size) * 255).astype(np.uint8)


def pressed(base, center, axes, angle_deg, shift=25.0, noise=1.5, seed=0):
    """The base with an elliptical patch of changed colour and sensor noise."""
    mask = np.zeros(base.shape[:2], np.uint8)
    cv2.ellipse(mask, (int(center[0]), int(center[1])), (int(axes[0]), int(axes[1])), angle_deg, 0, 360, 1, -1)
    rng = np.random.default_rng(seed)
    img = base.astype(float) + shift * mask[..., None] * np.array([1.0, -0.6, 0.8]) + rng.normal(0, noise, base.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("size", [(320, 240), (240, 320)])
def test_a_synthetic_elliptical_press_is_found_in_both_orientations(size):
    base = base_image(size)
    center, axes, angle = (size[1] * 0.45, size[0] * 0.55), (50, 30), 30.0
    e = ContactArea(base)(pressed(base, center, axes, angle))
    assert e is not None
    assert np.hypot(e.center[0] - center[0], e.center[1] - center[1]) < 3
    np.testing.assert_allclose(e.axes, axes, rtol=0.1)
    assert abs(np.rad2deg(e.angle) - angle) < 5
    assert e.area == pytest.approx(np.pi * e.axes[0] * e.axes[1])


def test_no_contact_gives_none_and_strict_mode_raises():
    base = base_image()
    rng = np.random.default_rng(1)
    noisy = np.clip(base + rng.normal(0, 2.0, base.shape), 0, 255).astype(np.uint8)
    assert ContactArea(base)(base) is None and ContactArea(base)(noisy) is None
    with pytest.raises(NoContact):
        ContactArea(base, strict=True)(noisy)
    with pytest.raises(ValueError, match="differ in size"):
        ContactArea(base)(base_image((240, 320)))
    assert delta_p(base, base) == 0 and delta_p(pressed(base, (100, 150), (40, 30), 0), base) > 0


def test_the_benchs_synthesised_press_is_found_where_the_object_pressed():
    depth = np.zeros((16, 12))
    depth[6:10, 3:7] = 0.001                      # a press left of centre, rows 6-9, cols 3-6 of the pad
    img = optical_tactile_image(depth, size=(320, 240))
    e = ContactArea((background_image((320, 240)) * 255).astype(np.uint8))(img)
    assert e is not None
    # the press's centre in image pixels: columns 3-6 of 12 -> x ~ 5 / 11 * 239, rows 6-9 of 16 -> y ~ 7.5 / 15 * 319
    assert abs(e.center[0] - 4.5 / 11 * 239) < 12 and abs(e.center[1] - 7.5 / 15 * 319) < 12


def test_the_real_digit_presses_are_found_within_half_their_radius(shared_data):
    folder = shared_data / "tactile" / "digit_presses"
    if not folder.is_dir():
        pytest.skip("the DIGIT presses are not present")
    base = cv2.imread(str(folder / "median_bg_DERIVED.png"))
    labels = np.loadtxt(folder / "csv" / "annotate.csv", delimiter=",")
    images = sorted((folder / "qt_images").glob("*.png"))
    assert len(images) == len(labels) == 5
    area = ContactArea(base)
    for path, (x, y, r) in zip(images, labels):
        e = area(cv2.imread(str(path)))
        assert e is not None, path.name
        assert np.hypot(e.center[0] - x, e.center[1] - y) < r / 2, path.name
    rng = np.random.default_rng(0)
    assert area(base) is None
    assert area(np.clip(base + rng.normal(0, 2.0, base.shape), 0, 255).astype(np.uint8)) is None
    # the other orientation: rotate image and base together
    e = ContactArea(np.rot90(base).copy())(np.rot90(cv2.imread(str(images[0]))).copy())
    x, y, _ = labels[0]
    assert np.hypot(e.center[0] - y, e.center[1] - (base.shape[1] - 1 - x)) < labels[0][2] / 2


def test_the_real_digit_presses_meet_the_size_targets(shared_data):
    folder = shared_data / "tactile" / "digit_presses"
    if not folder.is_dir():
        pytest.skip("the DIGIT presses are not present")
    presses = load_labelled_presses(folder)
    area = ContactArea(presses.base)
    found = [area(img) for img in presses.images]
    iou = [iou_with_circle(e, c, img.shape) for e, c, img in zip(found, presses.circles, presses.images)]
    ratio = [area_ratio(e, c) for e, c in zip(found, presses.circles)]
    assert all(e is not None for e in found)
    assert np.median(iou) >= 0.75
    assert np.mean([0.8 <= r <= 1.25 for r in ratio]) >= 0.8
    # the detected region, which the ring refines, overstated them (the earlier boundary)
    region = [area_ratio(ContactArea(presses.base, boundary="region")(img), c)
              for img, c in zip(presses.images, presses.circles)]
    assert np.median(region) > 1.3 and np.median(ratio) < 1.2


def dome_press(radius_px: float, size=(240, 320), depth=0.0015, noise=1.0, seed=0, full_depth=0.001):
    """A sphere's imprint (a dome of contact radius ``radius_px``) through the gel model: a
    realistic blurred rim, as the bench and a real gel show it."""
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w]
    r2 = ((xx - w * 0.55) ** 2 + (yy - h * 0.45) ** 2) / radius_px ** 2
    indentation = depth * np.clip(1 - r2, 0, None)           # depth - r^2 / 2R, zero at the contact's rim
    img = optical_tactile_image(indentation, size, full_depth=full_depth).astype(float)
    img += np.random.default_rng(seed).normal(0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("radius", [25.0, 30.0, 45.0])
def test_a_synthetic_press_of_known_radius_has_its_area_within_10_percent(radius):
    # radii like the real presses' (24-30 px); much smaller contacts are widened by the gel's blur
    base = base_image((240, 320))
    e = ContactArea(base)(dome_press(radius))
    assert e is not None
    assert e.area == pytest.approx(np.pi * radius ** 2, rel=0.10)
    np.testing.assert_allclose(e.center, (320 * 0.55, 240 * 0.45), atol=1.5)


def test_the_region_ellipse_takes_in_the_shading_around_a_small_press():
    base = base_image((240, 320))
    ring, region = ContactArea(base)(dome_press(25.0)), ContactArea(base, boundary="region")(dome_press(25.0))
    assert region.area > 1.2 * np.pi * 25.0 ** 2 > ring.area


def test_a_faint_press_gets_a_lower_confidence_than_a_crisp_one():
    base = base_image((240, 320))
    crisp = ContactArea(base)(dome_press(30.0))
    faint = ContactArea(base)(dome_press(30.0, depth=0.0001, noise=2.0))
    assert crisp is not None and faint is not None
    assert crisp.confidence > 0.95 and faint.confidence < crisp.confidence - 0.1
    assert 0 <= faint.confidence <= 1 and faint.contrast < crisp.contrast / 5


def test_the_benchs_sphere_press_has_the_pads_true_contact_area():
    from tvgd.sim.bench import Bench, BenchConfig, GripperConfig, PlacedObject, Scene
    from tvgd.sim.episodes import WorldGrasp, run_grasp
    from tvgd.sim.objects import SimObject
    size, grid = (240, 320), (32, 24)
    bench = Bench(Scene((PlacedObject(SimObject("sphere", (0.03,), 0.1, 0.8), (0.0, 0.0)),)),
                  BenchConfig(gripper=GripperConfig(pad_grid=grid)))
    rec = run_grasp(bench, WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.08), force=5.0, object_index=0, record=False)
    pressure = rec.grip_pressure[0]
    true = (pressure > 0.02 * pressure.max()).sum() * size[0] * size[1] / (grid[0] * grid[1])
    e = ContactArea(base_image(size), relative=0.15)(bench.optical_images(size, pressure=rec.grip_pressure)[0])
    assert e is not None and e.area == pytest.approx(true, rel=0.2)


def test_the_gel_keeps_the_shape_of_a_deep_press():
    pressure = np.array([[0.0, 1e5, 2e5, 1e6]])
    depth = gel_indentation(pressure)
    assert depth.max() == pytest.approx(GEL_MAX_INDENTATION)
    np.testing.assert_allclose(depth / depth.max(), pressure / pressure.max())    # scaled, not clipped flat
    light = gel_indentation(pressure * 1e-3)
    np.testing.assert_allclose(light, pressure * 1e-3 * GEL_COMPLIANCE)


def test_labelled_presses_are_checked(tmp_path):
    from tvgd.io import DataFormatError
    (tmp_path / "qt_images").mkdir()
    (tmp_path / "csv").mkdir()
    base = base_image((320, 240))
    cv2.imwrite(str(tmp_path / "base.png"), base)
    cv2.imwrite(str(tmp_path / "qt_images" / "0000.png"), base)
    (tmp_path / "csv" / "annotate.csv").write_text("10,20,5\n30,40,6\n")
    with pytest.raises(DataFormatError, match="expected 1 rows of center_x,center_y,radius"):
        load_labelled_presses(tmp_path)
    (tmp_path / "csv" / "annotate.csv").write_text("10,20,5\n")
    assert load_labelled_presses(tmp_path).circles.tolist() == [[10, 20, 5]]
    (tmp_path / "csv" / "annotate.csv").write_bytes(b"\xef\xbb\xbf10,20,5\r\n")      # Excel's "CSV UTF-8"
    assert load_labelled_presses(tmp_path).circles.tolist() == [[10, 20, 5]]
    for row, message in [("-5000,1e9,5", r"annotate.csv:1: centre \(-5000, 1e\+09\) of 0000.png lies outside its "
                                         r"240x320 image"),
                         ("10,20,1e-300", r"annotate.csv:1: radius 1e-300 of 0000.png must be between 1 px"),
                         ("10,20,1e300", r"annotate.csv:1: value beyond float32's range"),
                         ("10,20,1e30", r"annotate.csv:1: radius 1e\+30 of 0000.png must be between"),
                         ("10,20,nan", r"annotate.csv:1: not a number in center_x,center_y,radius")]:
        (tmp_path / "csv" / "annotate.csv").write_text(row + "\n")
        with pytest.raises(DataFormatError, match=message):
            load_labelled_presses(tmp_path)
    (tmp_path / "csv" / "annotate.csv").write_text("10,20,5\n")
    # a huge image is refused from its header, before it is decoded
    header = b"\x89PNG\r\n\x1a\n" + (13).to_bytes(4, "big") + b"IHDR" + (16000).to_bytes(4, "big") * 2
    (tmp_path / "qt_images" / "0000.png").write_bytes(header + bytes(20))
    with pytest.raises(DataFormatError, match=r"0000.png: a 16000x16000 image is far larger .* not decoded"):
        load_labelled_presses(tmp_path)
    (tmp_path / "qt_images" / "0000.png").write_bytes(b"GIF89a" + bytes(30))
    with pytest.raises(DataFormatError, match=r"0000.png: not a PNG image"):
        load_labelled_presses(tmp_path)


def test_a_press_over_the_whole_pad_is_no_larger_than_the_pad():
    # a flat face pressed over the whole pad shows as a ring along the frame: the boundary ends
    # at the frame, and the area counts only the sensor's field of view
    size = (240, 320)
    img = optical_tactile_image(np.full((16, 16), 0.001), size=size)
    e = ContactArea(base_image(size), relative=0.15)(img)
    assert e is not None
    assert 0.5 * size[0] * size[1] < e.area <= size[0] * size[1]
