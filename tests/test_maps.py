import numpy as np
import pytest

from tvgd.grasp import GraspRectangles, angle_difference, detect_grasps, render_grasp_maps
from tvgd.tactile import FSRModel


def one_rect(angle=0.4, opening=60.0, jaw=24.0, center=(50.0, 60.0), volts=None):
    return GraspRectangles.from_params(np.array([center]), np.array([angle]), np.array([opening]),
                                       np.array([jaw]), volts)


def test_maps_cover_the_centre_third_with_the_grasp_values():
    r = one_rect()
    m = render_grasp_maps(r, (120, 120), width_scale=150.0, force_target=np.array([[0.2, -0.4]]))
    on = m["q"] > 0
    assert on.sum() == pytest.approx(60 / 3 * 24, rel=0.08)          # a third of the rectangle
    assert on[60, 50] and not on[60, 50 + 15]                        # centre in, outer third out
    np.testing.assert_allclose(m["cos2"][on], np.cos(0.8), atol=1e-6)
    np.testing.assert_allclose(m["sin2"][on], np.sin(0.8), atol=1e-6)
    np.testing.assert_allclose(m["width"][on], 60 / 150, atol=1e-6)
    np.testing.assert_allclose(m["force"][0][on], 0.2, atol=1e-6)
    np.testing.assert_allclose(m["force"][1][on], -0.4, atol=1e-6)
    assert (m["force_mask"] == m["q"]).all()
    assert m["force"].shape == (2, 120, 120)
    assert (m["cos2"][~on] == 0).all()


def test_unlabelled_rectangles_are_out_of_the_force_mask():
    r = GraspRectangles(np.concatenate([one_rect(center=(30, 30)).corners, one_rect(center=(90, 90)).corners]))
    m = render_grasp_maps(r, (120, 120), 150.0, np.array([[0.5, 0.5], [np.nan, np.nan]]))
    assert m["force_mask"][30, 30] == 1 and m["force_mask"][90, 90] == 0
    assert m["q"][90, 90] == 1 and m["force"][0, 90, 90] == 0


def test_width_is_clipped():
    m = render_grasp_maps(one_rect(opening=300.0, jaw=30.0), (120, 120), 150.0)
    assert m["width"].max() == 1.0


def test_detect_grasps_recovers_rendered_grasp():
    angle = -1.2
    m = render_grasp_maps(one_rect(angle=angle, opening=72, jaw=30, volts=np.array([[3.0, 3.0]])),
                          (120, 120), 150.0, np.array([[0.3, 0.1]]))
    grasps = detect_grasps(m["q"], m["cos2"], m["sin2"], m["width"], m["force"], width_scale=150.0, n_grasps=3)
    assert len(grasps) == 1
    g = grasps[0]
    # the smoothed quality is flat inside the drawn centre third: any pixel of it is the grasp
    cx, cy = int(round(g.center[0])), int(round(g.center[1]))
    assert m["q"][cy, cx] == 1 and np.hypot(cx - 50, cy - 60) <= 15
    assert np.degrees(angle_difference(g.angle, angle)) < 2
    assert g.opening == pytest.approx(72, abs=2)        # de-normalised with the training scale
    # the force comes out in newtons: target 0.3 is 2.5 * 1.3 = 3.25 V, (3.25 - 5.084) / -0.126 N
    assert g.force == pytest.approx(tuple(FSRModel().target_to_newtons(np.array([0.3, 0.1]))), abs=0.2)
    assert g.force == pytest.approx(((3.25 - 5.084) / -0.126, (2.75 - 5.084) / -0.126), abs=0.2)


def test_detect_grasps_threshold_and_min_distance():
    q = np.zeros((100, 100), np.float32)
    q[20, 20], q[25, 25], q[70, 70] = 1.0, 0.9, 0.1
    z = np.zeros_like(q)
    g = detect_grasps(q, z + 1, z, z, width_scale=150, n_grasps=5, threshold=0.05, smooth=False)
    assert [p.center for p in g] == [(20.0, 20.0), (70.0, 70.0)]   # (25, 25) is within 20 px of a peak
    g = detect_grasps(q, z + 1, z, z, width_scale=150, n_grasps=5, threshold=0.2, smooth=False)
    assert len(g) == 1


def test_angle_smoothing_does_not_average_across_the_wrap():
    q = np.zeros((60, 60), np.float32)
    q[25:35, 25:35] = 1
    cos2 = np.full_like(q, np.cos(2 * np.radians(89)))
    sin2 = np.full_like(q, np.sin(2 * np.radians(89)))
    sin2[:, 30:] *= -1                                           # right half at -89 degrees
    g = detect_grasps(q, cos2, sin2, np.full_like(q, 0.2), width_scale=150)[0]
    assert abs(np.degrees(g.angle)) > 80



def test_peak_values_equal_the_fully_blurred_maps(rng):
    from tvgd.grasp import smooth_maps
    q = rng.random((80, 90)).astype(np.float32)
    cos2, sin2, width = (rng.uniform(-1, 1, (80, 90)).astype(np.float32) for _ in range(3))
    force = rng.uniform(-1, 1, (2, 80, 90)).astype(np.float32)
    grasps = detect_grasps(q, cos2, sin2, width, force, width_scale=100.0, n_grasps=5, min_distance=10, threshold=0.0)
    q_s, angle, width_s, force_s = smooth_maps(q, cos2, sin2, width, force)
    assert len(grasps) == 5
    for g in grasps:
        c, r = int(g.center[0]), int(g.center[1])
        assert g.quality == pytest.approx(float(q_s[r, c]), abs=1e-6)
        assert g.angle == pytest.approx(float(angle[r, c]), abs=1e-4)
        assert g.opening == pytest.approx(float(width_s[r, c]) * 100, abs=1e-3)
        newtons = FSRModel().target_to_newtons(force_s[:, r, c].astype(np.float64))
        assert g.force == pytest.approx(tuple(newtons), abs=1e-3)
