"""``python -m bench.bench_web`` at the smallest size: every part runs against a real server process and its figures
hold (no tick dropped, a SIGKILL mid-trial loses and duplicates nothing, malformed input writes nothing and causes
no server error, an export is built). The benchmark's own numbers are in BENCHMARKS.md; this only keeps it working
when the study app's interfaces change (it broke once, silently, when ``run_bots`` took a new argument)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_bench_web_runs_every_part_at_the_smallest_size(tmp_path):
    figures = tmp_path / "web.json"
    command = [sys.executable, "-m", "bench.bench_web", "--bots", "2", "--seconds", "2", "--kills", "1",
               "--kill-budget", "120", "--malformed", "10", "--export-prefill", "1",
               "--parts", "load,kill,malformed,export", "--json", str(figures), "--print"]  # fmt: skip
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(figures.read_text())
    load, kill, malformed, export = (result[part] for part in ("load", "kill", "malformed", "export"))
    assert load["bots"] == 2 and load["ticks"] > 0 and load["dropped"] == 0
    assert kill["kills"] == 1 and kill["integrity_ok"] == 1
    assert kill["lost"] == 0 and kill["duplicated"] == 0 and kill["participants_complete"] >= 1
    assert malformed["server_errors"] == 0 and malformed["participants_written"] == malformed["trials_written"] == 0
    assert malformed["socket_messages"] == malformed["http_requests"] == 10
    assert export["exports"] >= 1 and export["dropped"] == 0
    for part in (load, kill, malformed, export):  # bots are created as `mindmeld-lfd bot` creates them: synthetic
        assert part["participants"]["total"] >= 1 and part["participants"]["synthetic"] == part["participants"]["total"]
    assert (load["participants"]["total"], malformed["participants"]["total"]) == (2, 1)
    assert "| measurement | result |" in done.stdout  # --print: the section, BENCHMARKS.md untouched


def test_no_tick_in_a_window_gives_a_dash_not_a_crash():
    """On a loaded machine the bots may time no tick before the first export is asked: that row says so."""
    import numpy as np
    from bench.web.harness import percentiles
    from bench.web.report import export_section

    assert percentiles(np.array([]))["ticks_timed"] == 0
    timed = percentiles(np.array([1.0, 2.0, 3.0, 40.0]))
    assert (timed["ticks_timed"], timed["p50_ms"], timed["max_ms"]) == (4, 2.5, 40.0)
    figures = {"quiet": percentiles(np.array([])), "exporting": timed, "bots": 2, "seconds": 2,
               "prefill_participants": 1, "trials_in_database": 3, "exports": 1, "export_mb": 0.1,
               "export_s_median": 1.0, "refused_429": 0, "dropped": 0, "load_average": [5.0]}  # fmt: skip
    rows = export_section(figures).splitlines()
    assert rows[2].endswith("| 0 | - | - | - |") and "| 4 | 2.5 ms |" in rows[3]
