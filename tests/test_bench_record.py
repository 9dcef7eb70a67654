"""bench/_record.py: a benchmark's rerun replaces its figures in BENCHMARKS.md and keeps the notes written under it."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("bench_record", ROOT / "bench" / "_record.py")
_record = importlib.util.module_from_spec(spec)
spec.loader.exec_module(_record)


def test_a_rerun_replaces_the_figures_keeps_the_notes_and_leaves_other_sections_alone(tmp_path):
    path = tmp_path / "BENCHMARKS.md"
    _record.record("alpha", "Alpha", "python -m bench.alpha", "| figure | 1.0 |", path=path)
    _record.record("beta", "Beta", "python -m bench.beta", "beta figures", path=path)
    text = path.read_text()
    # a person adds notes under the figures of alpha
    notes = f"{_record.NOTES}\nNotes: run beside the test suite; seed 3 stopped early.\n"
    path.write_text(text.replace("| figure | 1.0 |\n", "| figure | 1.0 |\n\n" + notes))
    _record.record("alpha", "Alpha", "python -m bench.alpha", "| figure | 2.0 |", path=path)
    _record.record("alpha", "Alpha", "python -m bench.alpha", "| figure | 3.0 |", path=path)
    text = path.read_text()
    alpha = text.split("<!-- bench:alpha -->")[1].split("<!-- /bench:alpha -->")[0]
    assert "| figure | 3.0 |" in alpha and "1.0" not in alpha and "2.0" not in alpha
    assert alpha.count("seed 3 stopped early") == 1 and alpha.index("3.0") < alpha.index("seed 3 stopped early")
    assert text.count("beta figures") == 1 and text.index("<!-- /bench:alpha -->") < text.index("<!-- bench:beta -->")
    # a section without notes is replaced whole, a new one is appended
    _record.record("beta", "Beta", "python -m bench.beta", "new beta", path=path)
    _record.record("gamma", "Gamma", "python -m bench.gamma", "gamma figures", path=path)
    text = path.read_text()
    assert "beta figures" not in text and "new beta" in text and text.rstrip().endswith("<!-- /bench:gamma -->")
    assert text.count("seed 3 stopped early") == 1


def test_each_section_names_the_numerical_libraries_it_ran_with(tmp_path):
    import numpy as np
    import torch

    path = tmp_path / "BENCHMARKS.md"
    _record.record("alpha", "Alpha", "python -m bench.alpha", "| figure | 1.0 |", path=path)
    machine = path.read_text().split("`python -m bench.alpha`  \n_")[1].splitlines()[0]
    assert f"numpy {np.__version__}" in machine and f"torch {torch.__version__}" in machine
