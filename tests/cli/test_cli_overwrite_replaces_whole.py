"""``--overwrite`` replaces an artifact whole: the files and sub-folders its writer left go before the new ones are
written (``cli.outputs.clear_output_folder``), so no figure of an old report stays beside the new one looking
current; every other name stays, and a refused command (any check) leaves the folder as it was."""

import sys
import warnings
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "analysis"))
from synthetic_store import write_study  # noqa: E402
from test_cli_outputs import _digest, refused  # noqa: E402

from mindmeld_lfd.cli import main  # noqa: E402

STALE = "fig7_a_section_this_study_lacks.png"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A simulated MIND MELD study (3 calibration + 3 test participants, 2 iterations, all synthetic)."""
    folder = tmp_path_factory.mktemp("study")
    write_study(folder / "study.db", n_test=3, iterations=2, tasks=1, bots=tuple(f"p0{i}" for i in range(6))).close()
    return folder


def _report(study, out, *options) -> int:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return main(["report", str(study), "--out", str(out), *map(str, options)])


@pytest.fixture
def old_report(study, tmp_path):
    """A report of ``study`` with a figure of a section the study lacks (an older report's) and a lab's notes."""
    out = tmp_path / "report"
    assert _report(study, out) == 0
    (out / "figures" / STALE).write_bytes(b"an old figure")
    (out / "notes.txt").write_text("the lab's notes")
    return out


def test_overwrite_removes_the_old_report_s_figure_and_keeps_other_files(study, old_report):
    written = sorted(p.name for p in (old_report / "figures").iterdir() if p.name != STALE)
    (old_report / "report.md").write_text("an old report")
    assert _report(study, old_report, "--overwrite") == 0
    assert sorted(p.name for p in (old_report / "figures").iterdir()) == written and len(written) >= 3
    assert not (old_report / "figures" / STALE).exists()
    assert (old_report / "report.md").read_text().startswith("# MIND MELD study report: mindmeld-study\n")
    assert (old_report / "notes.txt").read_text() == "the lab's notes"  # not the report's: left alone


def test_a_refused_overwrite_removes_nothing(study, old_report, tmp_path, capsys):
    """A check after the folder's (--participants people: a simulated study has none) refuses, nothing removed."""
    refused(["report", study, "--out", old_report, "--overwrite", "--participants", "people"], old_report, capsys,
            "--participants people: study 'mindmeld-study' has no people")  # fmt: skip
    assert (old_report / "figures" / STALE).exists()
    figures = old_report / "figures"  # a file where the report keeps its figures: refused before anything goes
    for p in figures.iterdir():
        p.unlink()
    figures.rmdir()
    figures.write_text("not a folder")
    refused(["report", study, "--out", old_report, "--overwrite"], old_report, capsys,
            f"{figures}: is a file, but a report keeps a folder there", "nothing was removed or written")  # fmt: skip


def test_an_unknown_file_beside_an_unmarked_report_still_refuses(study, tmp_path, capsys):
    """Without report_config.json a folder is a report only while it holds nothing else: a stranger file makes it
    other files, refused even with --overwrite, and nothing is removed."""
    out = tmp_path / "report"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / STALE).write_bytes(b"an old figure")
    (out / "report.md").write_text("an old report")
    (out / "notes.txt").write_text("the lab's notes")
    before = _digest(out)
    refused(["report", study, "--out", out, "--overwrite"], out, capsys, "holds other files (figures/, notes.txt,")
    assert _digest(out) == before and set(before) == {f"figures/{STALE}", "report.md", "notes.txt"}


def test_overwrite_removes_only_the_reports_own_kind_of_file_inside_figures(study, old_report):
    """figures/ is the report's, but a file of another type there (a lab's notes) is not its to remove."""
    (old_report / "figures" / "our_notes.txt").write_text("kept")
    assert _report(study, old_report, "--overwrite") == 0
    assert not (old_report / "figures" / STALE).exists()
    assert (old_report / "figures" / "our_notes.txt").read_text() == "kept"


def test_a_folder_holding_only_a_figures_folder_is_not_taken_for_a_report(study, tmp_path, capsys):
    """A lab's paper/ with its own plots in figures/ (no report file beside it) is other files: --overwrite refuses
    it and nothing is removed (before, it counted as a report, and --overwrite deleted the plots)."""
    out = tmp_path / "paper"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "our_plot.png").write_bytes(b"the lab's own plot")
    before = _digest(out)
    refused(["report", study, "--out", out, "--overwrite"], out, capsys, "holds other files (figures/")
    assert _digest(out) == before
