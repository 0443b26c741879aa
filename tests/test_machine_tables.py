"""benchmarks/_machine.py: a benchmark's printed Markdown tables are what its results file holds."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from _machine import markdown_tables  # noqa: E402


def test_printed_tables_are_split_in_order_with_their_notes_dropped_at_a_blank_line():
    text = ("machine: x\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\nnote\n| c |\n|---|\n| 3 |\n")
    assert markdown_tables(text) == {"table1": "| a | b |\n|---|---|\n| 1 | 2 |\n", "table2": "| c |\n|---|\n| 3 |\n"}


def test_paths_outside_the_repository_are_shown_by_name(tmp_path):
    from _machine import portable_argument
    data = tmp_path / "cornell"
    data.mkdir()
    assert portable_argument(str(data)) == "<cornell>"
    assert portable_argument(f"data.path={data}") == "data.path=<cornell>"
    assert portable_argument("--pairs") == "--pairs" and portable_argument("benchmarks") == "benchmarks"
