"""Property-based tests of the readers: a random table or label file, with or without one
random defect, is either read exactly or refused with a ``DataFormatError``; never read wrongly,
never a bare exception from deep inside."""

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tvgd.io import DataFormatError, read_cornell_rectangles
from tvgd.stability.table import read_tactile_table

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

# defects that must be refused; "bom" must be read exactly
TABLE_DEFECTS = [None, "bom", "duplicated_name", "text_cell", "empty_cell", "huge_cell", "inf_cell", "short_row",
                 "latin1_group", "empty_label"]


@st.composite
def tactile_tables(draw):
    n = draw(st.integers(2, 10))
    m = draw(st.integers(1, 5))
    values = draw(st.lists(st.lists(st.floats(-1e6, 1e6, allow_nan=False, width=32), min_size=m, max_size=m),
                           min_size=n, max_size=n))
    labels = draw(st.lists(st.sampled_from([0, 1]), min_size=n, max_size=n).filter(lambda v: len(set(v)) == 2))
    groups = draw(st.lists(st.sampled_from(["cup", "box", "can", "mug"]), min_size=n, max_size=n))
    defect = draw(st.sampled_from(TABLE_DEFECTS))
    row, col = draw(st.integers(0, n - 1)), draw(st.integers(0, m - 1))
    return np.array(values, dtype=np.float64), np.array(labels), groups, defect, row, col


def _table_bytes(values, labels, groups, defect, row, col) -> bytes:
    names = [f"t{j}" for j in range(values.shape[1])]
    if defect == "duplicated_name":
        names[col] = "stable" if len(names) == 1 else names[(col + 1) % len(names)]
    lines = [",".join(["object", "stable", *names])]
    for i, (v, y, g) in enumerate(zip(values, labels, groups)):
        cells = [repr(float(x)) for x in v]
        label = str(int(y))
        if i == row:
            if defect == "text_cell":
                cells[col] = "n/a"
            elif defect == "empty_cell":
                cells[col] = ""
            elif defect == "huge_cell":
                cells[col] = "1e308"
            elif defect == "inf_cell":
                cells[col] = "inf"
            elif defect == "short_row":
                cells = cells[:-1]
            elif defect == "latin1_group":
                g = g + "\u00e9"
            elif defect == "empty_label":
                label = ""
        lines.append(",".join([g, label, *cells]))
    text = "\n".join(lines) + "\n"
    if defect == "bom":
        text = "\ufeff" + text
    return text.encode("latin-1" if defect == "latin1_group" else "utf-8")


@SETTINGS
@given(tactile_tables())
def test_a_tactile_table_is_read_exactly_or_refused(case):
    values, labels, groups, defect, row, col = case
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "table.csv"
        path.write_bytes(_table_bytes(values, labels, groups, defect, row, col))
        try:
            table = read_tactile_table(path, group_column="object")
        except DataFormatError as e:
            assert defect not in (None, "bom"), f"a good table was refused: {e}"
            assert str(path) in str(e)
            return
    assert defect in (None, "bom"), f"defect {defect!r} was read as {table.features.tolist()}"
    np.testing.assert_array_equal(table.features, values)
    np.testing.assert_array_equal(table.stable, labels)
    assert table.groups.tolist() == groups
    assert table.feature_names == [f"t{j}" for j in range(values.shape[1])]


LABEL_DEFECTS = [None, "bom", "crlf", "text", "one_number", "missing_line", "inf", "huge", "latin1",
                 "collapsed", "crossed", "far"]        # the last three: well-formed numbers, no grasp


@st.composite
def rectangle_files(draw):
    """Rectangles as labellers draw them (centre, angle, opening and jaw of 2 px or more, corners
    in order, to the file's 3 decimals), one of them perhaps made defective."""
    k = draw(st.integers(1, 6))
    corners = []
    for _ in range(k):
        cx, cy = draw(st.integers(-50_000, 700_000)) / 1000, draw(st.integers(-50_000, 500_000)) / 1000
        a = draw(st.floats(-np.pi, np.pi))
        w, h = draw(st.floats(2.0, 200.0)), draw(st.floats(2.0, 100.0))
        u, v = np.array([np.cos(a), np.sin(a)]) * w / 2, np.array([-np.sin(a), np.cos(a)]) * h / 2
        corners.append(np.round([[cx, cy] - u - v, [cx, cy] + u - v, [cx, cy] + u + v, [cx, cy] - u + v], 3))
    nan_groups = draw(st.lists(st.booleans(), min_size=k, max_size=k))
    defect = draw(st.sampled_from(LABEL_DEFECTS))
    line = draw(st.integers(0, 4 * k - 1))
    if defect in ("collapsed", "crossed", "far") and nan_groups[line // 4]:
        defect = None                          # a NaN group is skipped whole: its shape is never read
    return np.array(corners, dtype=np.float64), nan_groups, defect, line


@SETTINGS
@given(rectangle_files())
def test_a_cornell_rectangle_file_is_read_exactly_or_refused(case):
    corners, nan_groups, defect, bad_line = case
    lines = []
    for c, nan in zip(corners, nan_groups):
        for j, (x, y) in enumerate(c):
            lines.append(f"NaN {y:.3f}" if nan and j == 1 else f"{x:.3f} {y:.3f}")
    if defect == "text":
        lines[bad_line] = "12.0 abc"
    elif defect == "one_number":
        lines[bad_line] = lines[bad_line].split()[0]
    elif defect == "missing_line":
        del lines[bad_line]
    elif defect == "inf":
        lines[bad_line] = "inf 3.0"
    elif defect == "huge":
        lines[bad_line] = "1e39 3.0"
    elif defect == "latin1":
        lines[bad_line] += " \u00b0"
    elif defect in ("collapsed", "crossed", "far"):
        g = 4 * (bad_line // 4)
        c = corners[bad_line // 4].copy()
        if defect == "collapsed":
            c[2], c[3] = c[1], c[0]
        elif defect == "crossed":
            c[[1, 2]] = c[[2, 1]]
        else:
            c[bad_line % 4] = [2e5, 3.0]
        lines[g:g + 4] = [f"{x:.3f} {y:.3f}" for x, y in c]
    text = ("\r\n" if defect == "crlf" else "\n").join(lines) + "\n"
    data = ("\ufeff" + text).encode() if defect == "bom" else text.encode("latin-1" if defect == "latin1" else "utf-8")
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "pcd0100cpos.txt"
        path.write_bytes(data)
        kept_expected = corners[~np.array(nan_groups)]
        try:
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rects, skipped = read_cornell_rectangles(path, allow_empty=True)
        except DataFormatError as e:
            assert defect not in (None, "bom", "crlf"), f"a good file was refused: {e}"
            assert str(path) in str(e)
            return
    assert defect in (None, "bom", "crlf"), f"defect {defect!r} was read as {rects.corners.tolist()}"
    assert skipped == sum(nan_groups)
    np.testing.assert_array_equal(rects.corners, kept_expected)
