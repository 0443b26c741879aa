"""benchmarks/report.py: the README's quoted tables are checked against the runs' results files."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TABLE = "| model | accuracy (%) |\n|---|---|\n| lr | 74.3 |\n"


def report(*args):
    return subprocess.run([sys.executable, str(REPO / "benchmarks" / "report.py"), *map(str, args)],
                          capture_output=True, text=True, cwd=REPO, timeout=60)


def setup(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "study.json").write_text(json.dumps({
        "name": "study", "date": "2026-12-18", "machine": "AMD EPYC (avx2), 2 cores", "command": "python train.py x=1",
        "tables": {"cv": TABLE}}))
    readme = tmp_path / "README.md"
    readme.write_text("# Benchmarks\n\ntext\n\n<!-- results study cv -->\nstale\n<!-- end results -->\n\nmore text\n")
    return readme, results


def test_write_then_check_passes_and_an_edited_figure_fails(tmp_path):
    readme, results = setup(tmp_path)
    assert report("--check", "--readme", readme, "--results", results).returncode == 1     # stale
    assert report("--write", "--readme", readme, "--results", results).returncode == 0
    text = readme.read_text()
    assert "_2026-12-18 · AMD EPYC (avx2), 2 cores · `python train.py x=1`_" in text and "| lr | 74.3 |" in text
    assert text.startswith("# Benchmarks\n\ntext\n") and text.endswith("more text\n")
    assert report("--check", "--readme", readme, "--results", results).returncode == 0
    readme.write_text(text.replace("74.3", "75.1"))                   # a figure edited by hand
    r = report("--check", "--readme", readme, "--results", results)
    assert r.returncode == 1 and "README:  | lr | 75.1 |" in r.stderr and "results: | lr | 74.3 |" in r.stderr


def test_a_quote_without_its_results_file_fails(tmp_path):
    readme, results = setup(tmp_path)
    readme.write_text(readme.read_text().replace("results study cv", "results other cv"))
    r = report("--check", "--readme", readme, "--results", results)
    assert r.returncode == 1 and "other.json: no results file" in r.stderr


def test_record_takes_a_run_directorys_tables_and_command(tmp_path):
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / "closed_loop.md").write_text(TABLE)
    (run / ".hydra" / "overrides.yaml").write_text("- +experiment=stability_ensemble\n- hydra.run.dir=/tmp/x\n")
    r = report("record", "stab", run, "--results", tmp_path / "results")
    assert r.returncode == 0, r.stderr
    saved = json.loads((tmp_path / "results" / "stab.json").read_text())
    assert saved["tables"] == {"closed_loop": TABLE} and saved["command"] == "python train.py +experiment=stability_ensemble"
    assert "cores" in saved["machine"]


def test_the_repository_readme_matches_its_results():
    r = report("--check")
    assert r.returncode == 0, r.stderr


def test_record_writes_only_a_plain_name_into_the_results_folder_never_into_a_run(tmp_path):
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / "metrics.md").write_text(TABLE)
    (run / "metrics.json").write_text('{"kept": 1}')
    (run / ".hydra" / "overrides.yaml").write_text("- +experiment=force_control\n")
    for name in ("../../escape", "/tmp/abs", "a/b", "..", ""):
        r = report("record", name, run, "--results", tmp_path / "results")
        assert r.returncode == 2 and "NAME must be a plain name" in r.stderr and "Traceback" not in r.stderr, name
    r = report("record", "ok", tmp_path / "missing", "--results", tmp_path / "results")
    assert r.returncode == 2 and "RUN_DIR is not a folder" in r.stderr and "Traceback" not in r.stderr
    r = report("record", "metrics", run, "--results", run)          # would overwrite the run's metrics.json
    assert r.returncode == 2 and "never written into a run folder" in r.stderr
    assert (run / "metrics.json").read_text() == '{"kept": 1}'
    assert not list(tmp_path.rglob("escape.json")) and not (tmp_path / "results").exists()


def test_a_damaged_or_edited_results_file_is_one_line_naming_it_and_the_field(tmp_path):
    readme, results = setup(tmp_path)
    good = json.loads((results / "study.json").read_text())
    for edit, message in [({"tables": {"cv": 3}}, "study.json: tables.cv: Input should be a valid string"),
                          ({"date": "yesterday"}, "study.json: date: String should match pattern"),
                          ({"name": "other"}, "study.json: field name is 'other', not the file's own name 'study'"),
                          ({"extra": 1}, "study.json: extra: Extra inputs are not permitted")]:
        (results / "study.json").write_text(json.dumps({**good, **edit}))
        r = report("--check", "--readme", readme, "--results", results)
        assert r.returncode == 1 and message in r.stderr and "Traceback" not in r.stderr, r.stderr
    (results / "study.json").write_text("{cut")
    r = report("--check", "--readme", readme, "--results", results)
    assert r.returncode == 1 and "study.json: not JSON" in r.stderr and "Traceback" not in r.stderr


def test_a_quoted_cell_is_checked_in_the_readme_and_in_a_docs_page(tmp_path):
    readme, results = setup(tmp_path)
    readme.write_text("The ensemble scores <!-- cell study cv | lr | accuracy (%) -->74.3<!-- /cell --> %.\n")
    page = tmp_path / "docs" / "stability.md"
    page.parent.mkdir()
    page.write_text("# Stability\n\n| model | ours |\n|---|---|\n"
                    "| lr | <!-- cell study cv \\| lr \\| accuracy (%) -->74.3<!-- /cell --> |\n")
    r = report("--check", "--readme", readme, "--readme", page, "--results", results)
    assert r.returncode == 0 and "2 quoted tables and cells in 2 documents, 0 differ" in r.stdout, r.stderr
    for stale in (readme, page):
        good = stale.read_text()
        stale.write_text(good.replace("-->74.3<", "-->75.0<"))
        r = report("--check", "--readme", readme, "--readme", page, "--results", results)
        assert r.returncode == 1 and f"{stale.name}:" in r.stderr and "quoted:  75.0" in r.stderr \
            and "results: 74.3" in r.stderr, r.stderr
        assert report("--write", "--readme", stale, "--results", results).returncode == 0
        assert stale.read_text() == good
    readme.write_text("<!-- cell study cv | svc | accuracy (%) -->1<!-- /cell -->\n")
    r = report("--check", "--readme", readme, "--results", results)
    assert r.returncode == 1 and "0 rows start with ['svc'] in a table with the column" in r.stderr


def test_a_cell_marker_in_a_table_row_escapes_its_pipes_so_the_figure_stays_in_its_cell(tmp_path):
    markdown = pytest.importorskip("markdown")           # Python-Markdown, the site's renderer (tensorboard's too)
    readme, results = setup(tmp_path)
    row = "| lr | <!-- cell study cv {0} lr {0} accuracy (%) -->74.3<!-- /cell --> |\n"
    readme.write_text("| model | ours |\n|---|---|\n" + row.format("|"))
    r = report("--check", "--readme", readme, "--results", results)
    assert r.returncode == 1 and "README.md:3: a cell marker inside a Markdown table row must escape" in r.stderr
    html = markdown.markdown(readme.read_text(), extensions=["tables"])
    assert "<td>&lt;!-- cell study cv</td>" in html and "74.3" not in html     # the figure was cut out of its row
    readme.write_text("| model | ours |\n|---|---|\n" + row.format("\\|"))
    assert report("--check", "--readme", readme, "--results", results).returncode == 0
    html = markdown.markdown(readme.read_text(), extensions=["tables"])
    assert "-->74.3<!-- /cell --></td>" in html and html.count("<td>") == 2
    readme.write_text(readme.read_text().replace("-->74.3<", "-->70<"))
    assert report("--write", "--readme", readme, "--results", results).returncode == 0
    assert readme.read_text() == "| model | ours |\n|---|---|\n" + row.format("\\|")     # rewritten, still escaped


def test_record_trials_computes_the_tables_from_the_trials_and_check_fails_on_one_changed_outcome(tmp_path):
    sys.path.insert(0, str(REPO / "tests"))
    from test_force_control import minimal_forces, synthetic_rows
    from tvgd.force_control.trials import write_trials_csv
    runs = []
    for seed in (0, 1):
        run = tmp_path / f"run{seed}"
        (run / ".hydra").mkdir(parents=True)
        (run / ".hydra" / "overrides.yaml").write_text(f"- +experiment=force_control\n- ckpt_path=s{seed}.ckpt\n")
        m = minimal_forces(n=6, seed=seed)
        write_trials_csv(run / "trials.csv", synthetic_rows(m, {k: 1.5 * f for k, f in m.items()}, split="calibration",
                                                           seed=seed) +
                         synthetic_rows(m, {k: 1.4 * f for k, f in m.items()}, seed=seed))
        runs.append(run)
    results, readme = tmp_path / "results", tmp_path / "README.md"
    readme.write_text("no quotes\n")
    r = report("record-trials", "fc", *runs, "--results", results)
    assert r.returncode == 0, r.stderr
    saved = json.loads((results / "fc.json").read_text())
    assert "| **mean of 2 seeds** |" in saved["tables"]["force_control"]
    assert saved["command"] == ("python evaluate.py +experiment=force_control ckpt_path=s0.ckpt && "
                                "python evaluate.py +experiment=force_control ckpt_path=s1.ckpt")
    assert report("--check", "--readme", readme, "--results", results).returncode == 0
    csv_path = results / "fc_trials.csv"
    lines = csv_path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if ",test," in line and ",predicted," in line and line.endswith(",held"))
    fields = lines[k].split(",")
    fields[-2:] = ["", "dropped"]                          # one trial's outcome changed, its force with it
    csv_path.write_text("\n".join(lines[:k] + [",".join(fields)] + lines[k + 1:]) + "\n")
    r = report("--check", "--readme", readme, "--results", results)
    assert r.returncode == 1 and "fc_trials.csv: the tables recomputed from it differ from fc.json" in r.stderr
    # the same seed twice is refused in one line
    r = report("record-trials", "fc2", runs[0], runs[0], "--results", results)
    assert r.returncode == 2 and "training seed 0" in r.stderr and "Traceback" not in r.stderr
