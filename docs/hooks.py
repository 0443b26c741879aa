"""MkDocs hooks: two pages of the site keep their one copy elsewhere in the repository, and are
read from it when the site is built (so they are never stale):

- the home page (``docs/index.md``) is the repository's ``README.md``;
- the benchmarks page (``docs/benchmarks.md``) is ``benchmarks/README.md``.

Their links are written for GitHub, relative to their own folder. Each link to a page of the site
is rewritten to that page (``docs/install.md`` from the README becomes ``install.md``,
``benchmarks/README.md#section`` becomes ``benchmarks.md#section``), anchors kept; a link to
anything else is left as it is, so the strict build names it if the site cannot serve it. The
anchors are the same on GitHub and on the site: ``mkdocs.yml`` gives the headings GitHub's ids."""

from __future__ import annotations

import re
from pathlib import Path, PurePosixPath

SOURCES = {"index.md": "README.md", "benchmarks.md": "benchmarks/README.md"}   # site page -> its one copy
PAGES = {source: page for page, source in SOURCES.items()}
LINK = re.compile(r'(\]\(|src=")([^)"#\s]+)')      # a Markdown link's or an image's target, up to any anchor


def site_target(target: str, folder: PurePosixPath) -> str | None:
    """The site page (or file under ``docs/``) that ``target``, relative to ``folder`` of the
    repository, names; None when it is not one (a URL, a file outside ``docs/``)."""
    if "://" in target or target.startswith(("mailto:", "/")):
        return None
    parts: list[str] = []
    for part in (folder / target).parts:
        if part == "..":
            if not parts:
                return None
            parts.pop()
        elif part != ".":
            parts.append(part)
    path = "/".join(parts)
    if path in PAGES:
        return PAGES[path]
    return path[len("docs/"):] if path.startswith("docs/") else None


def site_links(text: str, source: str) -> str:
    """``text`` of the repository file ``source`` with its links to site pages made site-relative."""
    folder = PurePosixPath(source).parent

    def fix(m: re.Match) -> str:
        target = site_target(m.group(2), folder)
        return m.group(1) + (target if target is not None else m.group(2))
    return LINK.sub(fix, text)


def on_page_read_source(page, config):
    source = SOURCES.get(page.file.src_uri)
    if source is None:
        return None
    path = Path(config.config_file_path).parent / source
    return site_links(path.read_text(encoding="utf-8"), source)
