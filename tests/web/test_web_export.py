"""``GET /api/export``: built in a process of its own (the server's ticks keep the GIL), one at a time."""

import io
import json
import tempfile
import zipfile

import pandas as pd
from web_helpers import AUTH, create, run_over_socket

import mindmeld_lfd.store
import mindmeld_lfd.store.export
from mindmeld_lfd.teachers import Population, Truth


def _not_here(*args, **kwargs):
    raise AssertionError("export_study ran inside the server process")


def test_export_is_built_in_another_process_and_its_file_deleted(make_client, task_set, monkeypatch, tmp_path):
    client = make_client()
    (link,) = create(client, 1)
    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})
    run_over_socket(client, link["token"], Population(1, seed=3).teacher(0, truth))
    # the export must not run here: in this process every way to export_study fails
    monkeypatch.setattr(mindmeld_lfd.store.export, "export_study", _not_here)
    monkeypatch.setattr(mindmeld_lfd.store, "export_study", _not_here)
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    response = client.get("/api/export", headers=AUTH)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/zip"
    assert 'filename="mindmeld-calibration-export.zip"' in response.headers["content-disposition"]
    archive = zipfile.ZipFile(io.BytesIO(response.content))
    tables = ("trials", "all_trials", "participants", "ticks", "embeddings", "policies", "events", "surveys")
    assert sorted(archive.namelist()) == sorted(["study.json", *(f"{t}.parquet" for t in tables)])
    trials = pd.read_parquet(io.BytesIO(archive.read("all_trials.parquet")))
    assert len(trials) == 16 and trials["participant"].unique().tolist() == ["p001"]
    ticks = pd.read_parquet(io.BytesIO(archive.read("ticks.parquet")))
    assert len(ticks) == sum(t.rollout.length for t in task_set.tasks)
    assert json.loads(archive.read("study.json"))["tables"]["all_trials"]["rows"] == 16
    assert list(temp.iterdir()) == []  # the zip and its folder are gone once sent


def test_a_second_export_meanwhile_is_429(make_client):
    client = make_client()
    state = client.app.state.study
    assert state.export_lock.acquire(timeout=5.0)  # as if an export were being built
    try:
        response = client.get("/api/export", headers=AUTH)
        assert response.status_code == 429 and response.headers["retry-after"] == "10"
        assert "an export is being built" in response.json()["detail"]
    finally:
        state.export_lock.release()
    assert client.get("/api/export", headers=AUTH).status_code == 200


def test_an_export_refused_in_the_process_is_a_409_with_its_line(make_client):
    client = make_client(study="a-study")
    state = client.app.state.study
    object.__setattr__(state.config, "study", "no-such-study")  # the store has no such study
    response = client.get("/api/export", headers=AUTH)
    assert response.status_code == 409
    assert response.json()["detail"].startswith("no study 'no-such-study' in sqlite:///")
