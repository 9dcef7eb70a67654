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


def imported_layers(path: Path) -> set[str]:
    """The ``mindmeld_lfd`` layers a module imports (at its top or inside functions)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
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


def test_the_check_sees_imports_inside_functions(tmp_path):
    module = tmp_path / "m.py"
    module.write_text(
        "import numpy\n\ndef f():\n    from mindmeld_lfd.store import StudyStore\n    import mindmeld_lfd.cli\n"
    )
    assert imported_layers(module) == {"store", "cli"}
