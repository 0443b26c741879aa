"""ContactArea on synthetic presses, both image orientations, and the real DIGIT samples."""

import cv2
import numpy as np
import pytest

from tvgd.tactile import optical_tactile_image
from tvgd.tactile.contact import ContactArea, NoContact, delta_p
from tvgd.tactile.optical import background_image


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
