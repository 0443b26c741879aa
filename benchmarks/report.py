"""The figures in benchmarks/README.md come from the results files the runs wrote.

    python benchmarks/report.py record NAME RUN_DIR     # a run's tables -> benchmarks/results/NAME.json
    python benchmarks/report.py --check                  # fails when a quoted table differs from its results
    python benchmarks/report.py --write                  # rewrites the quoted tables from the results
    python benchmarks/report.py record-trials NAME RUN_DIR...   # force-control runs' trials -> NAME_trials.csv + NAME.json

A results file (``benchmarks/results/NAME.json``) holds the tables of one run as Markdown, with
the date, the machine and the command that made them. ``record`` takes them from an experiment's
run directory (its ``*.md`` tables and the command from Hydra's ``.hydra/overrides.yaml``);
benchmark scripts write theirs with ``_machine.record_results``. In the README a quoted table
sits between two markers, and ``--check`` compares it with the results file, line by line:

    <!-- results NAME TABLE -->
    _2026-12-18 · AMD EPYC (...), 2 cores · `python train.py +experiment=...`_

    | the table, exactly as the run wrote it |
    <!-- end results -->

A single figure in prose or in a summary table is quoted from a cell of a results table: the
row is named by its first cells (joined by `` / `` where the first cell alone is not unique), the
column by its header, and ``--check`` compares the text between the markers with that cell:

    <!-- cell NAME TABLE | ROW | COLUMN -->0.86<!-- /cell -->

Inside a row of a Markdown table the marker's pipes are escaped, ``<!-- cell NAME TABLE \\| ROW
\\| COLUMN -->``: GitHub and the site split a row on every unescaped ``|``, an HTML comment's
included, which would cut the figure out of its cell. ``--check`` refuses an unescaped marker there.

``--check`` reads ``benchmarks/README.md``, the repository's ``README.md``, ``docs/*.md`` and the
model cards ``checkpoints/*.md`` (``--readme`` names other files instead).

Experiments measured trial by trial keep their trials beside their results: the force-control
experiment's ``results/NAME_trials.csv`` (one row per grasp, every training seed), from which
``record-trials`` computes ``NAME.json`` and which ``--check`` recomputes it from, so an edited
trial fails the check as an edited table does:

    python benchmarks/report.py record-trials NAME RUN_DIR [RUN_DIR ...]   # each run's trials.csv, merged

Nothing here runs a benchmark: ``--write`` only copies tables from results that exist, so a
figure changes in the README only when somebody ran what produced it.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
README = HERE / "README.md"
DOCUMENTS = [README, HERE.parent / "README.md", *sorted((HERE.parent / "docs").glob("*.md")),
             *sorted((HERE.parent / "checkpoints").glob("*.md"))]        # the shipped models' cards
BLOCK = re.compile(r"<!-- results (\S+) (\S+) -->\n(.*?)<!-- end results -->", re.S)
# the separator is "|", or "\|" inside a table row (kept as found when a cell is rewritten)
CELL = re.compile(r"<!-- cell (\S+) (\S+) (\\?\|) (.+?) \\?\| (.+?) -->(.*?)<!-- /cell -->", re.S)
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")     # a plain file name: no folder, no ".."


class RecordError(ValueError):
    """A bad NAME, RUN_DIR or results folder for ``record``: one line, no traceback."""


def render(result: dict, table: str) -> str:
    """A quoted table: its provenance line, then the table as the run wrote it."""
    if table not in result["tables"]:
        raise KeyError(f"results {result['name']!r} have no table {table!r} (they have {sorted(result['tables'])})")
    return (f"_{result['date']} · {result['machine']} · `{result['command']}`_\n\n"
            f"{result['tables'][table].strip()}\n")


class ResultsFile(BaseModel):
    """What ``_machine.save_results`` writes: the tables of one run and where they came from."""
    model_config = ConfigDict(extra="forbid", strict=True)
    name: str = Field(pattern=NAME.pattern)
    date: str = Field(pattern=r"\d{4}-\d{2}-\d{2}")
    machine: str = Field(max_length=1000)
    command: str = Field(max_length=20000)
    tables: dict[str, str] = Field(max_length=1000)


def load_results(results_dir: Path, name: str) -> dict:
    """``results_dir/NAME.json``, checked against ``ResultsFile`` (a damaged or edited file is one
    line naming it and the field: ``FileNotFoundError`` when it is missing, ``KeyError`` otherwise,
    as ``check`` reports both)."""
    path = results_dir / f"{name}.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no results file; run what produces it, then `report.py record`")
    try:
        result = ResultsFile.model_validate(json.loads(path.read_text()))
    except json.JSONDecodeError as e:
        raise KeyError(f"{path}: not JSON ({e})") from None
    except ValidationError as e:
        err = e.errors(include_url=False)[0]
        where = ".".join(map(str, err["loc"])) or "the file"
        raise KeyError(f"{path}: {where}: {err['msg']}") from None
    if result.name != name:
        raise KeyError(f"{path}: field name is {result.name!r}, not the file's own name {name!r}")
    return result.model_dump()


def table_cell(result: dict, table: str, row: str, column: str) -> str:
    """The text of one cell of a results table: among the Markdown tables in it (a results table
    may hold several, with prose between), the one row whose first cells are ``row`` (split on
    `` / ``) in a table with the column ``column``."""
    if table not in result["tables"]:
        raise KeyError(f"results {result['name']!r} have no table {table!r} (they have {sorted(result['tables'])})")
    blocks, current = [], []
    for line in result["tables"][table].splitlines() + [""]:
        if line.strip().startswith("|"):
            current.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif current:
            blocks.append(current)
            current = []
    keys = row.split(" / ")
    found = [(rows[0], r) for rows in blocks if len(rows) >= 3 and column in rows[0]
             for r in rows[2:] if r[:len(keys)] == keys]
    if len(found) != 1:
        raise KeyError(f"results {result['name']!r}/{table}: {len(found)} rows start with {keys} in a table with "
                       f"the column {column!r} (one expected)")
    header, cells = found[0]
    return cells[header.index(column)]


def _check_cells(readme: Path, text: str, results_dir: Path) -> list[str]:
    problems = []
    for m in CELL.finditer(text):
        name, table, separator, row, column, quoted = m.groups()
        line = text[:m.start()].count("\n") + 1
        in_table_row = text[text.rfind("\n", 0, m.start()) + 1:m.start()].lstrip().startswith("|")
        if in_table_row and separator == "|":
            problems.append(f"{readme.name}:{line}: a cell marker inside a Markdown table row must escape its "
                            f"pipes as \\| (an unescaped | splits the row there): {name}/{table} [{row} | {column}]")
        try:
            expected = table_cell(load_results(results_dir, name), table, row, column)
        except (FileNotFoundError, KeyError) as e:
            problems.append(f"{readme.name}:{line}: {e.args[0] if e.args else e}")
            continue
        if quoted.strip() != expected:
            problems.append(f"{readme.name}:{line}: {name}/{table} [{row} | {column}] differs from "
                            f"{results_dir.name}/{name}.json\n  quoted:  {quoted.strip()}\n  results: {expected}")
    return problems


def check(readme: Path = README, results_dir: Path = RESULTS) -> list[str]:
    """Every quoted table or cell that differs from its results file (or lacks one), as messages."""
    text = readme.read_text()
    problems = _check_cells(readme, text, results_dir)
    for m in BLOCK.finditer(text):
        name, table, quoted = m.groups()
        line = text[:m.start()].count("\n") + 1
        try:
            expected = render(load_results(results_dir, name), table)
        except (FileNotFoundError, KeyError) as e:
            problems.append(f"{readme.name}:{line}: {e.args[0] if e.args else e}")
            continue
        if quoted.strip() != expected.strip():
            ours, theirs = quoted.strip().splitlines(), expected.strip().splitlines()
            k = next((i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b), min(len(ours), len(theirs)))
            problems.append(f"{readme.name}:{line + 1 + k}: {name}/{table} differs from "
                            f"{results_dir.name}/{name}.json\n  README:  {ours[k] if k < len(ours) else '(missing)'}\n"
                            f"  results: {theirs[k] if k < len(theirs) else '(missing)'}")
    return problems


TRIALS_TABLE = "force_control"        # the table a trials file's results hold


def _trials_tables(csv_path: Path) -> str:
    from tvgd.force_control.trials import report_from_csv
    return report_from_csv(csv_path)[1]


def check_trials(results_dir: Path = RESULTS) -> list[str]:
    """Every ``NAME_trials.csv`` whose tables, recomputed, differ from ``NAME.json``'s."""
    from tvgd.errors import DataFormatError
    problems = []
    for csv_path in sorted(Path(results_dir).glob("*_trials.csv")):
        name = csv_path.name[:-len("_trials.csv")]
        try:
            stored = load_results(results_dir, name)["tables"].get(TRIALS_TABLE)
            recomputed = _trials_tables(csv_path)
        except (FileNotFoundError, KeyError, DataFormatError, ValueError) as e:
            problems.append(f"{csv_path.name}: {e.args[0] if e.args else e}")
            continue
        if stored is None or stored.strip() != recomputed.strip():
            ours, theirs = (stored or "").strip().splitlines(), recomputed.strip().splitlines()
            k = next((i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b), min(len(ours), len(theirs)))
            problems.append(f"{csv_path.name}: the tables recomputed from it differ from {name}.json/{TRIALS_TABLE}\n"
                            f"  results:    {ours[k] if k < len(ours) else '(missing)'}\n"
                            f"  recomputed: {theirs[k] if k < len(theirs) else '(missing)'}")
    return problems


def record_trials(name: str, run_dirs: list[Path], results_dir: Path = RESULTS) -> Path:
    """Force-control run directories (one per training seed) -> ``NAME_trials.csv``, their trials
    merged, and ``NAME.json``, its tables computed from that file."""
    import datetime

    import yaml

    from _machine import portable_argument, save_results
    from tvgd.force_control.trials import read_trials_csv, write_trials_csv
    if not NAME.fullmatch(name) or ".." in name:
        raise RecordError(f"NAME must be a plain name (letters, digits, '_', '-', '.'; no folder), got {name!r}")
    rows, commands, seeds = [], [], {}
    for run_dir in map(Path, run_dirs):
        csv_path = run_dir / "trials.csv"
        if not csv_path.is_file():
            raise RecordError(f"{run_dir}: no trials.csv; is it a force-control run directory?")
        these = read_trials_csv(csv_path)
        for seed in {r.seed for r in these}:
            if seed in seeds:
                raise RecordError(f"{run_dir}: training seed {seed} is in {seeds[seed]} too; one run per seed")
            seeds[seed] = run_dir
        rows += these
        overrides = run_dir / ".hydra" / "overrides.yaml"
        args = [a for a in yaml.safe_load(overrides.read_text()) if not a.startswith("hydra.")] if overrides.is_file() else []
        commands.append("python evaluate.py " + " ".join(map(portable_argument, args)))
    csv_path = write_trials_csv(Path(results_dir) / f"{name}_trials.csv", rows)
    stamp = max((Path(d) / "trials.csv").stat().st_mtime for d in run_dirs)
    return Path(save_results(name, {TRIALS_TABLE: _trials_tables(csv_path)}, " && ".join(commands),
                             datetime.date.fromtimestamp(stamp).isoformat(), results_dir))


def write(readme: Path = README, results_dir: Path = RESULTS) -> int:
    """Rewrite every quoted table from its results file; returns how many changed."""
    text = readme.read_text()
    changed = 0

    def replace(m):
        nonlocal changed
        name, table, quoted = m.groups()
        new = render(load_results(results_dir, name), table)
        changed += quoted.strip() != new.strip()
        return f"<!-- results {name} {table} -->\n{new}<!-- end results -->"
    out = BLOCK.sub(replace, text)

    def replace_cell(m):
        nonlocal changed
        name, table, separator, row, column, quoted = m.groups()
        new = table_cell(load_results(results_dir, name), table, row, column)
        changed += quoted.strip() != new
        return f"<!-- cell {name} {table} {separator} {row} {separator} {column} -->{new}<!-- /cell -->"
    out = CELL.sub(replace_cell, out)
    if changed:
        tmp = readme.with_suffix(".md.tmp")
        tmp.write_text(out)
        tmp.replace(readme)
    return changed


def record(name: str, run_dir: Path, results_dir: Path = RESULTS, command: str | None = None) -> Path:
    """An experiment's run directory -> ``results_dir/NAME.json``: its Markdown tables, the date
    its metrics were written, the machine and the command."""
    import datetime

    from _machine import portable_argument, save_results
    if not NAME.fullmatch(name) or ".." in name:
        raise RecordError(f"NAME must be a plain name (letters, digits, '_', '-', '.'; no folder), got {name!r}")
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RecordError(f"{run_dir}: RUN_DIR is not a folder (an experiment's run directory was expected)")
    results = Path(results_dir).resolve()
    if results == run_dir.resolve() or run_dir.resolve() in results.parents or (results / ".hydra").exists():
        raise RecordError(f"{results_dir}: a results file is never written into a run folder; record into "
                          "benchmarks/results/")
    tables = {p.stem: p.read_text() for p in sorted(run_dir.glob("*.md"))}
    if not tables:
        raise FileNotFoundError(f"{run_dir}: no *.md tables; is it an experiment's run directory?")
    if command is None:
        overrides = run_dir / ".hydra" / "overrides.yaml"
        if not overrides.is_file():
            raise FileNotFoundError(f"{overrides}: not found; give the command with --command")
        import yaml
        args = [a for a in yaml.safe_load(overrides.read_text()) if not a.startswith("hydra.")]
        hydra_file = run_dir / ".hydra" / "hydra.yaml"
        script = yaml.safe_load(hydra_file.read_text())["hydra"]["job"]["name"] if hydra_file.is_file() else "train"
        command = f"python {script}.py " + " ".join(map(portable_argument, args))
    stamp = max(p.stat().st_mtime for p in run_dir.glob("*.md"))
    return Path(save_results(name, tables, command, datetime.date.fromtimestamp(stamp).isoformat(), results_dir))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="fail when a quoted table differs from its results")
    ap.add_argument("--write", action="store_true", help="rewrite the quoted tables from the results files")
    ap.add_argument("--readme", type=Path, action="append",
                    help="a document to check (repeatable); default: benchmarks/README.md, README.md, docs/*.md, checkpoints/*.md")
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--command", help="with record: the command, when the run directory has no Hydra overrides")
    ap.add_argument("action", nargs="*", help="record NAME RUN_DIR, or record-trials NAME RUN_DIR [RUN_DIR ...]")
    a = ap.parse_args(argv)
    if a.action:
        if not ((a.action[0] == "record" and len(a.action) == 3) or
                (a.action[0] == "record-trials" and len(a.action) >= 3)):
            ap.error("the actions are: record NAME RUN_DIR; record-trials NAME RUN_DIR [RUN_DIR ...]")
        from tvgd.errors import DataFormatError
        try:
            if a.action[0] == "record":
                print(record(a.action[1], Path(a.action[2]), a.results, a.command))
            else:
                print(record_trials(a.action[1], [Path(d) for d in a.action[2:]], a.results))
        except (RecordError, FileNotFoundError, DataFormatError, ValueError) as e:
            print(f"report.py {a.action[0]}: {e}", file=sys.stderr)
            return 2
        return 0
    documents = a.readme or [d for d in DOCUMENTS if d.is_file()]
    if a.write:
        print(f"{sum(write(d, a.results) for d in documents)} quoted tables and cells rewritten")
    problems = check_trials(a.results) + [p for d in documents for p in check(d, a.results)]
    for p in problems:
        print(p, file=sys.stderr)
    texts = [d.read_text() for d in documents]
    quoted = sum(len(BLOCK.findall(t)) + len(CELL.findall(t)) for t in texts)
    n_trials = len(list(Path(a.results).glob("*_trials.csv")))
    print(f"{quoted} quoted tables and cells in {len(documents)} documents, {len(problems)} differ from their results "
          f"({n_trials} trials files recomputed)")
    return 1 if problems and (a.check or a.write) else 0


if __name__ == "__main__":
    sys.exit(main())
