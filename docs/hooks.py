"""MkDocs hooks: the site's home page is the repository's README, with its links made relative
to ``docs/`` (so the README stays the one copy of what it says)."""

from __future__ import annotations

from pathlib import Path


def on_page_read_source(page, config):
    if page.file.src_uri != "index.md":
        return None
    readme = Path(config.config_file_path).parent / "README.md"
    return readme.read_text(encoding="utf-8").replace("](docs/", "](").replace('src="docs/', 'src="')
