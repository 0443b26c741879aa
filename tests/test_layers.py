"""Dependencies point one way: a subpackage imports only from the layers below its own.

The order is written here once; docs/layout.md describes it. Every import counts,
including those inside functions (read from the source, nothing is imported).
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "tvgd"

# lowest first; a package may import from any layer below its own, never from its own or above
LAYERS = [
    {"errors"},                                         # the two exceptions for bad input
    {"tactile"},                                        # sensor models (the FSR, optical images, contact area)
    {"grasp"},                                          # planar grasp geometry and the Cornell metric
    {"io"},                                             # readers and writers of every file
    {"parallel", "inputs", "cv"},                       # process pools and chunked builds; network-input normalisation;
                                                        # cross-validation folds that keep groups apart
    {"sim", "datasets", "models", "evaluation"},        # the bench; HDF5 datasets; the networks; metrics: siblings
    {"lit", "planning"},                                # LightningModules; the robot-side planner
    {"stability", "height", "contact_learning", "force_control"},   # the methods over the bench, siblings
    {"pipelines"},                                      # the glue behind the entry points
]
LAYER = {name: k for k, names in enumerate(LAYERS) for name in names}


def _package(path: Path) -> str:
    return path.relative_to(ROOT).with_suffix("").parts[0]


def _imported_packages(path: Path, source: str | None = None) -> set[tuple[str, int]]:
    """(top-level tvgd subpackage, line) for every import in the file (or in ``source``, read as that file)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    here = parts[:-1]                     # the package the module sits in (for __init__ too)
    found = set()
    for node in ast.walk(ast.parse(path.read_text() if source is None else source)):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = here[:len(here) - (node.level - 1)] if node.level > 1 else here
            target = base + (node.module.split(".") if node.module else [])
            if target:
                found.add((target[0], node.lineno))
            else:                          # ``from .. import x`` at the top: x is the subpackage
                found.update((alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("tvgd."):
            found.add((node.module.split(".")[1], node.lineno))
        elif isinstance(node, ast.Import):
            found.update((a.name.split(".")[1], node.lineno) for a in node.names if a.name.startswith("tvgd."))
    return found


def test_every_subpackage_has_a_layer():
    packages = {_package(p) for p in ROOT.rglob("*.py") if p.parent != ROOT or p.name != "__init__.py"}
    assert packages - {"__main__"} <= set(LAYER), f"give these a layer in LAYERS: {packages - set(LAYER)}"


def test_no_upward_or_sideways_import_between_subpackages():
    wrong = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.parent == ROOT and path.name == "__init__.py":
            continue                       # the package root may gather anything
        mine = _package(path)
        for target, line in _imported_packages(path):
            if target != mine and target in LAYER and LAYER[target] >= LAYER[mine]:
                wrong.append(f"{path.relative_to(ROOT.parent)}:{line}: {mine} imports {target}")
    assert not wrong, "imports against the layer order:\n" + "\n".join(sorted(wrong))


def test_the_check_sees_upward_and_relative_imports():
    source = "from ..models import build_network\nfrom . import errors\nimport tvgd.sim.bench\nfrom .. import lit\n"
    found = _imported_packages(ROOT / "io" / "reader.py", source)
    assert found == {("models", 1), ("io", 2), ("sim", 3), ("lit", 4)}
