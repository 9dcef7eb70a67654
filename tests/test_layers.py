"""DESIGN.md's layer map holds: a layer imports only the layers above it in the map (study/, the protocols that
compose the layers, also the store and the analysis)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "mindmeld_lfd"
LAYERS = ("sim", "expert", "tasks", "teachers", "style", "meld", "lfd", "reciprocal", "study", "store", "analysis",
          "web", "cli")  # fmt: skip
"""DESIGN.md's table, in its order: data flows from the first to the last."""
COMPOSES = {"study": {"store", "analysis"}}
"""A protocol composes the layers (DESIGN.md): the layers below it it may use as well."""


def imported_layers(path: Path, package: Path = PACKAGE) -> set[str]:
    """The ``mindmeld_lfd`` layers a module under ``package`` imports (at its top or inside functions; absolute,
    ``from mindmeld_lfd import layer`` and relative imports)."""
    here = ["mindmeld_lfd", *path.relative_to(package).parts[:-1]]
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = ".".join(here[: len(here) - node.level + 1] if node.level else [])
            module = ".".join(part for part in (base, node.module or "") if part)
            names += [module] + [f"{module}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
    return {name.split(".")[1] for name in names if name.startswith("mindmeld_lfd.") and name.split(".")[1] in LAYERS}


def test_no_layer_imports_one_below_it_in_the_map():
    wrong = []
    for layer in LAYERS:
        allowed = set(LAYERS[: LAYERS.index(layer) + 1]) | COMPOSES.get(layer, set())
        for path in sorted((PACKAGE / layer).rglob("*.py")):
            wrong += [f"{path.relative_to(PACKAGE)} imports {other}/" for other in imported_layers(path) - allowed]
    assert wrong == []


def test_the_check_sees_every_form_of_import(tmp_path):
    (tmp_path / "reciprocal").mkdir()
    module = tmp_path / "reciprocal" / "m.py"
    module.write_text(
        "import numpy\n\ndef f():\n    from mindmeld_lfd.store import StudyStore\n    import mindmeld_lfd.cli\n"
    )
    assert imported_layers(module, tmp_path) == {"store", "cli"}
    module.write_text("from mindmeld_lfd import analysis\nfrom ..web import app\nfrom .coach import Coach\n")
    assert imported_layers(module, tmp_path) == {"analysis", "web", "reciprocal"}
