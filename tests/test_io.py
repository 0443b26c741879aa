import warnings

import numpy as np
import pytest

from tvgd.grasp import angle_difference
from tvgd.io import (DataFormatError, FSRModel, find_cornell_samples, find_jacquard_samples, load_cornell_sample,
                     load_jacquard_sample, pcd_to_depth, read_cornell_rectangles, read_depth, read_force_labels,
                     read_jacquard_grasps, read_rgb, write_cornell_sample, write_depth, write_jacquard_grasps,
                     write_rgb)
from tvgd.datasets import synthetic_box_scene

RECT_A = "10 20\n50 20\n50 40\n10 40\n"
RECT_B = "100 120\n150 120\n150 140\n100 140\n"
RECT_NAN = "NaN NaN\n1 2\n3 4\n5 6\n"


def test_nan_group_is_skipped_counted_and_does_not_shift_others(tmp_path):
    p = tmp_path / "pcd0100cpos.txt"
    p.write_text(RECT_A + RECT_NAN + RECT_B)
    with pytest.warns(UserWarning, match="skipped 1 rectangle"):
        rects, skipped = read_cornell_rectangles(p)
    assert skipped == 1 and len(rects) == 2
    np.testing.assert_allclose(rects.corners[1, 0], [100, 120])
    np.testing.assert_allclose(rects.corners[1, 3], [100, 140])


@pytest.mark.parametrize("text, match", [
    ("10 20\n50 x\n50 40\n10 40\n", r"pcd0100cpos.txt:2: not a number"),
    ("10 20 30\n", r"pcd0100cpos.txt:1: expected 2 numbers"),
    ("10 20\n50 20\n50 40\n", r"3 lines is not a multiple of 4"),
    ("\n\n", r"empty rectangle file"),
])
def test_bad_rectangle_files_name_the_file_and_line(tmp_path, text, match):
    p = tmp_path / "pcd0100cpos.txt"
    p.write_text(text)
    with pytest.raises(DataFormatError, match=match):
        read_cornell_rectangles(p)


def test_cornell_sample_round_trip_with_forces(tmp_path, rng):
    rgb, depth, pos, neg, _ = synthetic_box_scene(rng)
    write_cornell_sample(tmp_path, "pcd0100", rgb, depth, pos, neg)
    assert (tmp_path / "tactile" / "pcd0100cpos_force.txt").is_file()
    [sample] = find_cornell_samples(tmp_path)
    assert sample.name == "pcd0100" and sample.number == 100
    data = load_cornell_sample(sample, with_negatives=True)
    np.testing.assert_array_equal(data["rgb"], rgb)
    np.testing.assert_allclose(data["depth"], depth)
    np.testing.assert_allclose(data["positives"].corners, pos.corners, atol=1e-3)
    np.testing.assert_allclose(data["positives"].volts, pos.volts, atol=1e-4)
    np.testing.assert_allclose(data["negatives"].corners, neg.corners, atol=1e-3)
    assert not list(tmp_path.glob(".*"))  # atomic writes leave no temporary files


def test_missing_rgb_and_depth_are_named(tmp_path):
    (tmp_path / "pcd0100cpos.txt").write_text(RECT_A)
    with pytest.raises(DataFormatError, match=r"no RGB image beside it \(expected pcd0100r.png\)"):
        find_cornell_samples(tmp_path)
    write_rgb(tmp_path / "pcd0100r.png", np.zeros((48, 64, 3), np.uint8))
    with pytest.raises(DataFormatError, match=r"no depth image .*pcd0100d.tiff.*cornell_pcd_to_depth"):
        find_cornell_samples(tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataFormatError, match="no pcdXXXXcpos.txt"):
        find_cornell_samples(tmp_path / "empty")


def test_image_size_mismatch_and_bad_depth(tmp_path):
    (tmp_path / "pcd0100cpos.txt").write_text(RECT_A)
    write_rgb(tmp_path / "pcd0100r.png", np.zeros((48, 64, 3), np.uint8))
    write_depth(tmp_path / "pcd0100d.tiff", np.ones((40, 64), np.float32))
    [s] = find_cornell_samples(tmp_path)
    with pytest.raises(DataFormatError, match=r"pcd0100d.tiff: depth is 64x40 but the RGB image pcd0100r.png is 64x48"):
        load_cornell_sample(s)
    d = np.ones((48, 64), np.float32)
    d[3, 4] = np.nan
    write_depth(tmp_path / "pcd0100d.tiff", d)
    with pytest.raises(DataFormatError, match="1 non-finite depth pixels"):
        read_depth(tmp_path / "pcd0100d.tiff")
    (tmp_path / "broken.png").write_bytes(b"not a png")
    with pytest.raises(DataFormatError, match="broken.png: cannot be decoded"):
        read_rgb(tmp_path / "broken.png")


def test_force_labels_parse_attach_and_errors(tmp_path):
    (tmp_path / "tactile").mkdir()
    f = tmp_path / "tactile" / "pcd0100cpos_force.txt"
    f.write_text(RECT_A + "3.2 3.4\n" + RECT_NAN + "1 1\n")
    with pytest.warns(UserWarning, match="skipped 1 force-labelled"):
        corners, volts, skipped = read_force_labels(f)
    assert skipped == 1 and volts.tolist() == [[3.2, 3.4]]
    f.write_text(RECT_A + "3.2 9.0\n")
    with pytest.raises(DataFormatError, match=r"pcd0100cpos_force.txt:5: fingertip voltages 3.2 9 outside"):
        read_force_labels(f)
    f.write_text(RECT_A)
    with pytest.raises(DataFormatError, match="not a multiple of 5"):
        read_force_labels(f)
    # a labelled grasp that is not among the positives: the files do not belong together
    f.write_text(RECT_B + "3.0 3.0\n")
    (tmp_path / "pcd0100cpos.txt").write_text(RECT_A)
    write_rgb(tmp_path / "pcd0100r.png", np.zeros((48, 64, 3), np.uint8))
    write_depth(tmp_path / "pcd0100d.tiff", np.ones((48, 64), np.float32))
    [s] = find_cornell_samples(tmp_path)
    with pytest.raises(DataFormatError, match="matches no rectangle of the cpos file"):
        load_cornell_sample(s)


def test_fsr_model_conversions():
    fsr = FSRModel()
    assert fsr.volts_to_newtons(5.084) == pytest.approx(0.0)
    assert fsr.newtons_to_volts(10.0) == pytest.approx(5.084 - 1.26)
    assert fsr.volts_to_target(2.5) == pytest.approx(0.0)
    assert fsr.volts_to_target(5.0) == pytest.approx(1.0)
    assert fsr.target_to_newtons(fsr.volts_to_target(fsr.newtons_to_volts(7.5))) == pytest.approx(7.5)
    custom = FSRModel(k=-0.2, b=4.0)
    assert custom.volts_to_newtons(3.0) == pytest.approx(5.0)


def test_jacquard_round_trip_and_angle_sign(tmp_path):
    p = tmp_path / "0_abc_grasps.txt"
    p.write_text("100;50;30;40;10\n")
    r = read_jacquard_grasps(p)
    assert np.degrees(r.angles[0]) == pytest.approx(-30)   # Jacquard theta is clockwise on the image
    np.testing.assert_allclose(r.centers[0], [100, 50])
    assert r.openings[0] == pytest.approx(40) and r.jaws[0] == pytest.approx(10)
    write_jacquard_grasps(tmp_path / "1_abc_grasps.txt", r)
    r2 = read_jacquard_grasps(tmp_path / "1_abc_grasps.txt")
    np.testing.assert_allclose(r2.corners, r.corners, atol=1e-3)
    p.write_text("100;50;30;40\n")
    with pytest.raises(DataFormatError, match=r"0_abc_grasps.txt:1: expected 5 numbers"):
        read_jacquard_grasps(p)
    p.write_text("100;50;30;-4;10\n")
    with pytest.raises(DataFormatError, match="non-positive opening"):
        read_jacquard_grasps(p)


def test_pcd_to_depth_distance_and_inpainting(tmp_path):
    h, w = 12, 16
    rows = []
    for idx in range(h * w):
        if idx in (5 * w + 7, 6 * w + 7):       # two missing pixels
            continue
        rows.append(f"0 0 {600 + idx % w} 0 {idx}")
    header = ("# .PCD v.7 - Point Cloud Data file format\nVERSION .7\nFIELDS x y z rgb index\nSIZE 4 4 4 4 4\n"
              f"TYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH {len(rows)}\nHEIGHT 1\nPOINTS {len(rows)}\nDATA ascii\n")
    p = tmp_path / "pcd0100.txt"
    p.write_text(header + "\n".join(rows) + "\n")
    d = pcd_to_depth(p, (h, w))
    assert d.dtype == np.float32 and np.isfinite(d).all()
    assert d[0, 3] == pytest.approx(0.603)
    assert 0.605 < d[5, 7] < 0.609   # filled from its neighbours (0.606 .. 0.608)
    p.write_text(header.replace("FIELDS x y z rgb index", "FIELDS x y z rgb idx") + "\n".join(rows))
    with pytest.raises(DataFormatError, match="no 'index' field"):
        pcd_to_depth(p, (h, w))
    # a blank header line is skipped; an infinite point, a Latin-1 byte, a fractional index are refused
    p.write_text(header.replace("VERSION .7\n", "VERSION .7\n\n") + "\n".join(rows) + "\n")
    assert pcd_to_depth(p, (h, w))[0, 3] == pytest.approx(0.603)
    p.write_text(header + "\n".join(["inf 0 600 0 0"] + rows[1:]) + "\n")
    with pytest.raises(DataFormatError, match=r"pcd0100.txt:11: 1 points with an infinite value"):
        pcd_to_depth(p, (h, w))
    p.write_bytes((header.replace("Point Cloud", "Point Cloud \xb0") + "\n".join(rows)).encode("latin-1"))
    with pytest.raises(DataFormatError, match="byte 0xb0 is not UTF-8"):
        pcd_to_depth(p, (h, w))
    p.write_text(header + "\n".join(["0 0 600 0 0.5"] + rows[1:]) + "\n")
    with pytest.raises(DataFormatError, match="non-integer pixel numbers"):
        pcd_to_depth(p, (h, w))


def test_real_cornell_samples(shared_data):
    samples = find_cornell_samples(shared_data / "cornell")
    assert len(samples) == 20 and samples[0].name == "01/pcd0100"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in samples:
            d = load_cornell_sample(s, with_negatives=True)
            assert d["rgb"].shape == (480, 640, 3) and d["depth"].shape == (480, 640)
            assert len(d["positives"]) > 0
            c = d["positives"].centers
            assert ((c >= 0) & (c < [640, 480])).all()
            assert 0.0 < float(np.median(d["depth"])) < 3.0
            assert 5 < float(np.median(d["positives"].openings)) < 200


def test_real_jacquard_sample(shared_data):
    samples = find_jacquard_samples(shared_data / "jacquard")
    assert len(samples) >= 3
    d = load_jacquard_sample(samples[0])
    assert d["rgb"].shape == (1024, 1024, 3) and d["depth"].dtype == np.float32
    rects = d["positives"]
    assert len(rects) == 50
    # the first line of the file: 532.79;517.95;-67.83;184.5;25.71
    np.testing.assert_allclose(rects.centers[0], [532.79, 517.95], atol=0.01)
    assert np.degrees(angle_difference(rects.angles[0], np.radians(67.8274))) < 1e-6
    # grasp centres fall on the object (the mask)
    import cv2
    mask = cv2.imread(str(samples[0].rgb).replace("_RGB.png", "_mask.png"), cv2.IMREAD_GRAYSCALE)
    on_object = [mask[int(y), int(x)] > 0 for x, y in rects.centers]
    assert np.mean(on_object) > 0.9


@pytest.mark.parametrize("text, match", [
    ("inf 20\n50 20\n50 40\n-inf 40\n", r"pcd0100cpos.txt:1: infinite value"),
    ("10 20\n50 20\n50 inf\n10 40\n", r"pcd0100cpos.txt:3: infinite value"),      # a single one is enough
])
def test_infinite_corners_are_refused_before_they_reach_opencv(tmp_path, text, match):
    p = tmp_path / "pcd0100cpos.txt"
    p.write_text(text)
    with pytest.raises(DataFormatError, match=match):
        read_cornell_rectangles(p)


def test_a_byte_order_mark_and_windows_line_ends_are_read(tmp_path):
    p = tmp_path / "pcd0100cpos.txt"
    p.write_bytes(b"\xef\xbb\xbf" + RECT_A.replace("\n", "\r\n").encode())
    rects, _ = read_cornell_rectangles(p)
    np.testing.assert_allclose(rects.corners[0], [[10, 20], [50, 20], [50, 40], [10, 40]])


def test_rectangles_outside_their_image_are_refused(tmp_path):
    p = tmp_path / "pcd0100cpos.txt"
    p.write_text(RECT_A + "700 20\n750 20\n750 40\n700 40\n")
    with pytest.raises(DataFormatError, match=r"pcd0100cpos.txt:5: rectangle lies entirely outside the 640x480 image"):
        read_cornell_rectangles(p, image_shape=(480, 640))
    p.write_text(RECT_A + "630 20\n680 20\n680 40\n630 40\n")          # partly inside: kept
    assert len(read_cornell_rectangles(p, image_shape=(480, 640))[0]) == 2


def test_force_voltages_must_be_readings_of_the_configured_sensor(tmp_path):
    p = tmp_path / "pcd0100cpos_force.txt"
    p.write_text(RECT_A + "5.9 4.0\n")                   # 5.9 V would be -6.5 N under U = -0.126 F + 5.084
    with pytest.raises(DataFormatError, match=r"pcd0100cpos_force.txt:5: fingertip voltages 5.9 4 outside"):
        read_force_labels(p)
    # another sensor's constants: the same reading is a force
    other = FSRModel(k=-0.1, b=6.5)
    corners, volts, _ = read_force_labels(p, other.voltage_range())
    np.testing.assert_allclose(other.volts_to_newtons(volts[0]), [6.0, 25.0])
    assert FSRModel().voltage_range() == pytest.approx((5.084 - 0.126 * 50 - 0.05, 5.084 + 0.05))


def test_two_force_labels_for_one_rectangle_are_reported(tmp_path, rng):
    rgb, depth, pos, neg, _ = synthetic_box_scene(rng)
    write_cornell_sample(tmp_path, "pcd0100", rgb, depth, pos, neg)
    label = tmp_path / "tactile" / "pcd0100cpos_force.txt"
    lines = label.read_text().splitlines()
    label.write_text("\n".join(lines + lines[:4] + ["3.0 3.1"]) + "\n")     # rectangle 1 labelled again
    with pytest.warns(UserWarning, match="grasps 1 and .* both label rectangle 1; grasp .*'s voltages are used"):
        data = load_cornell_sample(find_cornell_samples(tmp_path)[0])
    np.testing.assert_allclose(data["positives"].volts[0], [3.0, 3.1])


def test_depth_in_millimetres_is_named(tmp_path):
    write_depth(tmp_path / "d.tiff", np.full((4, 5), 650.0, np.float32))
    with pytest.raises(DataFormatError, match=r"d.tiff: median depth 650 looks like millimetres"):
        read_depth(tmp_path / "d.tiff")


@pytest.mark.parametrize("depth,share", [(np.zeros((6, 8)), "100%"), (-np.full((6, 8), 0.7), "100%"),
                                         (np.full((6, 8), 1e30), "100%")])
def test_depth_that_cannot_be_a_scene_is_refused_with_the_share_of_bad_pixels(tmp_path, depth, share):
    write_depth(tmp_path / "d.tiff", depth.astype(np.float32))
    with pytest.raises(DataFormatError, match=rf"d.tiff: {share} of its depth pixels lie outside \(0, 20\] m"):
        read_depth(tmp_path / "d.tiff")
    holes = np.full((6, 8), 0.7, np.float32)
    holes[:2] = 0.0                              # a third of the frame in holes: a raw sensor's, accepted
    write_depth(tmp_path / "holes.tiff", holes)
    assert read_depth(tmp_path / "holes.tiff").shape == (6, 8)


def test_the_depth_unit_check_samples_a_camera_frame_and_falls_back_to_every_pixel():
    from tvgd.io.images import depth_unit_problem
    rng = np.random.default_rng(0)
    metres = rng.uniform(0.5, 0.8, (480, 640))
    metres[:40] = 900.0                          # a band of outliers (a twelfth of the frame) is not a unit
    assert depth_unit_problem(metres) is None
    assert "median depth" in depth_unit_problem(metres * 1000)
    sparse = np.zeros((480, 640))                # almost nothing valid: too few in the sample, all pixels read
    sparse[::97, ::89] = 650.0
    assert "650 looks like millimetres" in depth_unit_problem(sparse)


@pytest.mark.parametrize("value", ["2_50", "1_000_000", "0x1p3", " 12 3", "infinity"])
def test_numbers_are_read_as_the_published_formats_write_them(tmp_path, value):
    """Python's float() reads digit separators ("2_50" is 250) and hexadecimal; no published
    format writes them: the Cornell rectangles and a tactile CSV refuse them, naming the line."""
    from tvgd.io.cornell import read_cornell_rectangles
    from tvgd.stability.table import read_tactile_table
    rect = tmp_path / "pcd0100cpos.txt"
    rect.write_text(f"{value.split()[0] if value.strip() != '12 3' else '12_3'} 20\n50 20\n50 40\n30 40\n")
    with pytest.raises(DataFormatError, match="pcd0100cpos.txt:1: (not a number|infinite)"):
        read_cornell_rectangles(rect)
    table = tmp_path / "grasps.csv"
    table.write_text(f"object,stable,t0,t1\nmug,1,0.5,{value}\nmug,0,0.1,0.2\n")
    with pytest.raises(DataFormatError, match="grasps.csv"):
        read_tactile_table(table, group_column="object")


def test_the_number_parser_takes_decimals_exponents_and_nan_only():
    from tvgd.io._text import parse_number
    assert [parse_number(t) for t in ("12", "-0.5", "+.5", "1e-3", "3.", "2E+2")] == [12, -0.5, 0.5, 1e-3, 3.0, 200.0]
    assert np.isnan(parse_number("NaN"))
    for bad in ("1_0", "", "1e", "e3", "0x10", "inf", "1,5", " 1"):
        with pytest.raises(ValueError):
            parse_number(bad)
    with pytest.raises(ValueError):
        parse_number("nan", allow_nan=False)
