site_name: tvgd
site_description: Tactile-aware robotic grasping, four published methods rebuilt end to end
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
      # GitHub's heading ids, so that a link to a section works on GitHub and on the site alike
      slugify: !!python/object/apply:pymdownx.slugs.slugify
        kwds:
          case: lower
validation:               # with strict: true, each of these fails the build
  anchors: warn          # a link to a section that does not exist
  omitted_files: warn    # a page of docs/ left out of the nav
nav:
  - Home: index.md
  - Install and run: install.md
  - Grasp + force:
      - Grasp + force detection: grasp-force.md
      - Force-controlled grasping: force-control.md
      - Simulated data and sim-to-real: sim-data.md
  - Stability:
      - Grasp stability: stability.md
  - Height:
      - Contact area of an optical tactile image: contact-area.md
      - Grasp height: height.md
  - Contact learning:
      - Contact-rich online learning: contact-learning.md
  - The bench:
      - The MuJoCo bench: bench.md
  - Formats:
      - Datasets and formats: datasets.md
      - Getting the data: data-sources.md
      - Geometry, metric and conventions: conventions.md
  - Performance:
      - Performance and precision: performance.md
      - Benchmarks: benchmarks.md
  - Checks:
      - What is checked: checks.md
  - Reference:
      - Glossary: glossary.md
      - Layout: layout.md
      - Credits and citing: credits.md
hooks:
  - docs/hooks.py
watch:                   # the pages docs/hooks.py reads from outside docs/
  - README.md
  - benchmarks/README.md
exclude_docs: |
  hooks.py
  figures.py
