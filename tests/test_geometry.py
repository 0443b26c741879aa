import numpy as np
import pytest

from tvgd.grasp import (Grasp, GraspRectangle, GraspRectangles, angle_difference, corners_from_params,
                        grasp_match, match_grasps, rectangle_iou, rectangle_iou_rasterised, wrap_angle)


def square(x0, y0, side):
    return np.array([[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]], float)


def test_corner_parameter_round_trip(rng):
    centers = rng.uniform(0, 300, (50, 2))
    angles = rng.uniform(-np.pi / 2, np.pi / 2, 50)
    openings, jaws = rng.uniform(10, 80, 50), rng.uniform(5, 40, 50)
    rects = GraspRectangles.from_params(centers, angles, openings, jaws)
    np.testing.assert_allclose(rects.centers, centers)
    np.testing.assert_allclose(angle_difference(rects.angles, angles), 0, atol=1e-9)
    np.testing.assert_allclose(rects.openings, openings)
    np.testing.assert_allclose(rects.jaws, jaws)
    g = rects[0].as_grasp()
    np.testing.assert_allclose(g.as_rectangle().corners, rects.corners[0])


def test_angle_convention_is_counter_clockwise_on_the_image():
    # opening edge pointing up on the image (y decreasing) is +90 deg, wrapped to -90
    r = GraspRectangle([[10, 20], [10, 10], [20, 10], [20, 20]])
    assert r.angle == pytest.approx(-np.pi / 2)
    r = GraspRectangle([[10, 20], [20, 10], [30, 20], [20, 30]])  # up-right: +45 deg
    assert np.degrees(r.angle) == pytest.approx(45)
    assert r.opening == pytest.approx(np.hypot(10, 10))


def test_wrap_and_angle_difference():
    assert wrap_angle(np.pi / 2) == pytest.approx(-np.pi / 2)
    assert angle_difference(np.radians(89), np.radians(-89)) == pytest.approx(np.radians(2))
    assert angle_difference(0.3, 0.3 + np.pi) == pytest.approx(0, abs=1e-12)


def test_transform_moves_corners_and_keeps_forces():
    rects = GraspRectangles(square(0, 0, 10)[None], np.array([[1.0, 2.0]]))
    m = np.array([[0, 1, 5], [-1, 0, 7]], float)   # rotate 90 deg counter-clockwise, shift
    out = rects.transformed(m)
    np.testing.assert_allclose(out.corners[0, 1], [5, -3])
    np.testing.assert_allclose(out.volts, [[1.0, 2.0]])
    assert angle_difference(out.angles[0], rects.angles[0] + np.pi / 2) < 1e-9


def test_iou_hand_cases():
    a = square(0, 0, 10)
    assert rectangle_iou(a, a) == pytest.approx(1.0)
    assert rectangle_iou(a, a[::-1]) == pytest.approx(1.0)          # orientation does not matter
    assert rectangle_iou(a, square(20, 20, 10)) == 0.0              # disjoint
    assert rectangle_iou(a, square(5, 0, 10)) == pytest.approx(50 / 150)
    assert rectangle_iou(a, square(2.5, 2.5, 5)) == pytest.approx(25 / 100)  # one inside the other
    assert rectangle_iou(a, square(10, 0, 10)) == pytest.approx(0.0)  # touching edges only
    # a square and the same square turned 45 degrees about its centre: octagon
    b = corners_from_params((5, 5), np.pi / 4, 10, 10)
    inter = 100 - 4 * (0.5 * (5 * (2 - np.sqrt(2))) ** 2)
    assert rectangle_iou(a, b) == pytest.approx(inter / (200 - inter))


def test_iou_broadcasts(rng):
    a = corners_from_params(rng.uniform(0, 50, (7, 2)), rng.uniform(-1, 1, 7), 30, 15)
    b = corners_from_params((25, 25), 0.2, 30, 15)
    out = rectangle_iou(a[:, None], np.stack([b, b])[None])
    assert out.shape == (7, 2)
    np.testing.assert_allclose(out[:, 0], [rectangle_iou(x, b) for x in a])


def test_grasp_match_angle_threshold_and_wrap_around():
    gt = corners_from_params((50, 50), np.radians(0), 40, 20)[None]
    for deg, expected in ((29, True), (31, False), (-29, True), (-31, False)):
        pred = corners_from_params((50, 50), np.radians(deg), 40, 20)[None]
        assert grasp_match(pred, gt).tolist() == [expected], deg
    gt89 = corners_from_params((50, 50), np.radians(89), 40, 20)[None]
    pred = corners_from_params((50, 50), np.radians(-89), 40, 20)[None]
    assert grasp_match(pred, gt89).tolist() == [True]


def test_grasp_match_iou_threshold_and_index():
    gt = GraspRectangles(np.stack([square(0, 0, 10), square(100, 100, 10)]))
    pred = np.stack([square(100, 102, 10), square(7, 0, 10), square(300, 300, 10), square(4, 0, 10)])
    # square(7, 0): IoU 30/170 < 0.25; square(4, 0): IoU 60/140 > 0.25
    assert match_grasps(pred, gt).tolist() == [1, -1, -1, 0]
    assert grasp_match(pred, gt).tolist() == [True, False, False, True]
    assert grasp_match(pred, gt, iou_threshold=0.5).tolist() == [True, False, False, False]
    assert grasp_match(np.zeros((0, 4, 2)), gt).shape == (0,)
    assert grasp_match(pred, np.zeros((0, 4, 2))).tolist() == [False] * 4


def test_exact_iou_agrees_with_rasterised_reference(rng):
    n = 400
    c = rng.uniform(100, 200, (n, 2))
    a = corners_from_params(c, rng.uniform(-1.6, 1.6, n), rng.uniform(20, 80, n), rng.uniform(10, 40, n))
    b = corners_from_params(c + rng.normal(0, 12, (n, 2)), rng.uniform(-1.6, 1.6, n),
                            rng.uniform(20, 80, n), rng.uniform(10, 40, n))
    exact = rectangle_iou(a, b)
    raster = np.array([rectangle_iou_rasterised(x, y) for x, y in zip(a, b)])
    assert np.abs(exact - raster).max() < 0.08
    assert np.mean((exact > 0.25) == (raster > 0.25)) >= 0.995


def test_bad_corner_shape_is_reported():
    with pytest.raises(ValueError, match="4, 2"):
        rectangle_iou(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="4x2"):
        GraspRectangle(np.zeros(8))


def test_grasp_object_corners():
    g = Grasp((10.0, 20.0), 0.0, 8.0, 4.0)
    np.testing.assert_allclose(g.corners[0], [6, 18])
    np.testing.assert_allclose(g.corners[1], [14, 18])


def _vectorised_match(pred, gt):
    """The full clip of every angle-passing pair, as match_grasps does for many pairs."""
    from tvgd.grasp.rectangles import _params_from_corners
    angle_ok = angle_difference(_params_from_corners(pred)[1][:, None],
                                _params_from_corners(gt)[1][None, :]) < np.radians(30)
    iou = np.where(angle_ok, rectangle_iou(pred[:, None], gt[None]), -1.0)
    best = iou.argmax(axis=1)
    return np.where(iou[np.arange(len(pred)), best] > 0.25, best, -1)


def test_the_per_image_fast_path_takes_the_full_clips_decisions(rng):
    from tvgd.datasets import synthetic_box_scene
    from tvgd.grasp import match_grasps
    layouts = []
    for _ in range(300):                       # random rectangles near each other
        m = int(rng.integers(1, 10))
        c = rng.uniform(100, 300, (m, 2))
        layouts.append(corners_from_params(c, rng.uniform(-1.6, 1.6, m), rng.uniform(20, 80, m),
                                           rng.uniform(10, 40, m)))
    for _ in range(30):                        # Cornell-like layouts: parallel labels along one object
        layouts.append(synthetic_box_scene(rng)[2].corners)
    decisions = 0
    for gt in layouts:
        r = GraspRectangles(gt)
        k = rng.integers(0, len(gt), 4)
        pred = corners_from_params(r.centers[k] + rng.normal(0, 8, (4, 2)), r.angles[k] + rng.normal(0, 0.5, 4),
                                   r.openings[k] * rng.uniform(0.6, 1.4, 4), r.jaws[k] * rng.uniform(0.6, 1.4, 4))
        fast = match_grasps(pred, gt)          # 4 x up to 9 pairs: the plain-Python path
        np.testing.assert_array_equal(fast, _vectorised_match(pred, gt))
        decisions += int((fast >= 0).sum())
    assert 0.2 < decisions / (4 * len(layouts)) < 0.9      # both kinds of decision were exercised


def test_the_fast_path_on_real_cornell_layouts(shared_data, rng):
    from tvgd.grasp import match_grasps
    from tvgd.io import find_cornell_samples, read_cornell_rectangles
    for sample in find_cornell_samples(shared_data / "cornell"):
        gt = read_cornell_rectangles(sample.cpos)[0]
        pred = gt.corners[:3] + rng.normal(0, 4, (min(3, len(gt)), 4, 2))
        np.testing.assert_array_equal(match_grasps(pred, gt.corners), _vectorised_match(pred, gt.corners))
