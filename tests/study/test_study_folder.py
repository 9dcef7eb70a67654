"""A study folder's config.json: written once, a rerun with other options refused, an added option tolerated."""

import json

import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study.study_folder import write_or_check_config


def test_a_config_written_before_an_option_existed_resumes_with_that_options_old_value(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"seed": 0}))  # an older study: no correction_gate key
    write_or_check_config(tmp_path, {"seed": 0, "correction_gate": False}, added={"correction_gate": False})
    with pytest.raises(ConfigError, match="differs in: correction_gate"):
        write_or_check_config(tmp_path, {"seed": 0, "correction_gate": True}, added={"correction_gate": False})
    with pytest.raises(ConfigError, match="differs in: correction_gate"):  # without the added default: refused
        write_or_check_config(tmp_path, {"seed": 0, "correction_gate": False})
    with pytest.raises(ConfigError, match="differs in: seed"):
        write_or_check_config(tmp_path, {"seed": 1, "correction_gate": False}, added={"correction_gate": False})
    assert json.loads((tmp_path / "config.json").read_text()) == {"seed": 0}  # never rewritten by a check


def test_a_study_begun_before_the_gate_and_censoring_options_resumes_and_its_policies_take_them(tmp_path):
    from mindmeld_lfd.study.runner import ADDED_OPTIONS
    from mindmeld_lfd.study.study_config import StudyConfig

    old = {k: v for k, v in StudyConfig().to_dict().items() if k not in ("correction_gate", "censored_corrections")}
    (tmp_path / "config.json").write_text(json.dumps(old))
    write_or_check_config(tmp_path, StudyConfig().to_dict(), added=ADDED_OPTIONS)  # resumes
    with pytest.raises(ConfigError, match="differs in: censored_corrections"):
        write_or_check_config(tmp_path, StudyConfig(censored_corrections=True).to_dict(), added=ADDED_OPTIONS)
    assert StudyConfig(censored_corrections=True).policy_config(3).censored_corrections is True
    assert StudyConfig().policy_config(3).censored_corrections is False


def test_the_software_is_recorded_once_and_a_resume_under_other_versions_warns_and_appends(
    tmp_path, monkeypatch, capsys
):
    import mindmeld_lfd.study.study_folder as study_folder
    from mindmeld_lfd.provenance import software_versions

    write_or_check_config(tmp_path, {"seed": 0})
    runs = json.loads((tmp_path / "software.json").read_text())["runs"]
    assert len(runs) == 1 and runs[0]["software"] == software_versions()
    write_or_check_config(tmp_path, {"seed": 0})  # a resume under the same versions: nothing new, no warning
    assert len(json.loads((tmp_path / "software.json").read_text())["runs"]) == 1
    assert capsys.readouterr().err == ""
    upgraded = {**software_versions(), "numpy": "99.0.0"}
    monkeypatch.setattr(study_folder, "software_versions", lambda: upgraded)
    write_or_check_config(tmp_path, {"seed": 0})
    runs = json.loads((tmp_path / "software.json").read_text())["runs"]
    assert [run["software"]["numpy"] for run in runs] == [software_versions()["numpy"], "99.0.0"]
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: warning:") and f"numpy {software_versions()['numpy']} -> 99.0.0" in err


def test_a_damaged_software_record_is_refused_by_name_and_left_as_it_was(tmp_path):
    write_or_check_config(tmp_path, {"seed": 0})
    (tmp_path / "software.json").write_text('{"runs": []}')
    with pytest.raises(ConfigError, match=r"software\.json is not a software record"):
        write_or_check_config(tmp_path, {"seed": 0})
    assert (tmp_path / "software.json").read_text() == '{"runs": []}'


def test_a_study_begun_before_the_software_record_gets_an_unknown_first_entry(tmp_path, capsys):
    from mindmeld_lfd.provenance import software_versions

    (tmp_path / "config.json").write_text(json.dumps({"seed": 0}))  # an older study: no software.json
    write_or_check_config(tmp_path, {"seed": 0})
    runs = json.loads((tmp_path / "software.json").read_text())["runs"]
    assert [run["software"] for run in runs] == [None, software_versions()] and runs[0]["started"] is None
    assert "began before its software versions were recorded" in capsys.readouterr().err
    write_or_check_config(tmp_path, {"seed": 0})  # then a resume under the same versions adds nothing
    assert len(json.loads((tmp_path / "software.json").read_text())["runs"]) == 2
