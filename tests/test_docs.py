"""The README and the documentation site: short, complete, built without a warning."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]


def test_the_readme_is_short_and_reaches_every_method_early():
    lines = (REPO / "README.md").read_text().splitlines()
    assert len(lines) <= 220
    head = "\n".join(lines[:120])
    for command in ("+experiment=ggcnn_force", "+experiment=force_control", "+experiment=stability_ensemble",
                    "data=tactile_table", "+experiment=height_regressor", "+experiment=contact_learner",
                    "source=cornell", "make demo"):
        assert command in head, command
    for figure in re.findall(r'src="(docs/figures/[^"]+)"', "\n".join(lines)):
        assert (REPO / figure).is_file(), figure


def test_every_page_is_in_the_navigation_and_every_nav_entry_exists():
    def entries(nav):
        for item in nav:
            for value in (item.values() if isinstance(item, dict) else [item]):
                yield from entries(value) if isinstance(value, list) else [value]
    config = yaml.safe_load((REPO / "mkdocs.yml").read_text().replace("!!python", "#"))
    listed = set(entries(config["nav"]))
    pages = {p.name for p in (REPO / "docs").glob("*.md")}
    assert listed == pages


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="the docs extra is not installed")
def test_the_site_builds_in_strict_mode(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                       cwd=REPO, capture_output=True, text=True, timeout=120, env={"NO_MKDOCS_2_WARNING": "1",
                                                                                   "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr[-2000:]
    home = (tmp_path / "site" / "index.html").read_text()
    assert "Quick start" in home and 'src="figures/sim_dataset.png"' in home     # the README, links into docs/
    bench = (tmp_path / "site" / "benchmarks" / "index.html").read_text()         # benchmarks/README.md
    assert "Summary by method" in bench and 'id="summary-by-method"' in bench
    assert 'href="benchmarks/#summary-by-method"' in home                          # rewritten for the site


def github_id(heading: str) -> str:
    """The id GitHub gives a heading (and the site, through mkdocs.yml's toc slugify)."""
    text = re.sub(r"<[^>]+>", "", heading).replace("`", "").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def headings(path: Path) -> list[tuple[int, str]]:
    """(level, id) of every Markdown heading of ``path`` outside code blocks."""
    found, fence = [], False
    for line in path.read_text().splitlines():
        if line.startswith("```"):
            fence = not fence
        elif not fence and (m := re.match(r"(#{1,6}) (.+)", line)):
            found.append((len(m.group(1)), github_id(m.group(2))))
    return found


def test_the_benchmarks_contents_and_every_link_into_them_name_their_sections():
    bench = REPO / "benchmarks" / "README.md"
    text = bench.read_text()
    ids = [i for _, i in headings(bench)]
    assert len(ids) == len(set(ids)), "a repeated heading gets another id on GitHub than on the site"
    contents = text.split("\n## Contents\n", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"\]\(#([^)]+)\)", contents))
    sections = {i for level, i in headings(bench) if level in (2, 3) and i != "contents"}
    assert sections <= listed, f"not in the contents: {sorted(sections - listed)}"
    links = [("benchmarks/README.md", a) for a in re.findall(r"\]\(#([^)]+)\)", text)]
    readme = (REPO / "README.md").read_text()
    links += [("README.md", a) for a in re.findall(r"\]\(benchmarks/README\.md#([^)]+)\)", readme)]
    for page in sorted((REPO / "docs").glob("*.md")):
        links += [(page.name, a) for a in re.findall(r"\]\(benchmarks\.md#([^)]+)\)", page.read_text())]
    broken = [link for link in links if link[1] not in ids]
    assert not broken, f"links to no section of benchmarks/README.md: {broken}"


@pytest.mark.slow
def test_the_figures_regenerate_at_a_tiny_size(tmp_path):
    r = subprocess.run([sys.executable, "docs/figures.py", "--scenes", "1", "--out", str(tmp_path)], cwd=REPO,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert {p.name for p in tmp_path.glob("*.png")} == {"sim_dataset.png", "episode.png"}
    assert all(p.stat().st_size > 10_000 for p in tmp_path.glob("*.png"))
