"""A real browser (Debian's Chromium, driven by Playwright) takes a practice task with the keyboard.

Skipped with a message when /usr/bin/chromium is absent; CI installs it (.ci/run). Set
MINDMELD_LFD_SCREENSHOTS=DIR to keep the screenshots (docs/study_app_*.png come from here).
"""

import os
import shutil
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from web_helpers import AUTH, Server

from mindmeld_lfd.store import StudyStore

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"no Chromium at {CHROMIUM} (apt-get install chromium)"),
]


def _keep(path: Path) -> None:
    folder = os.environ.get("MINDMELD_LFD_SCREENSHOTS")
    if folder:
        shutil.copy(path, Path(folder) / path.name)


def test_a_participant_completes_a_practice_task_with_the_keyboard(task_dir, task_set, tmp_path):
    playwright = pytest.importorskip("playwright.sync_api")
    db = tmp_path / "study.db"
    server = Server(db, task_dir, 1.0)  # real time: 10 Hz, the label is the wheel held at each tick
    server.args = (*server.args[:-1], 1)  # a 1 s countdown
    server.start()
    try:
        link = httpx.post(
            server.url + "/api/participants", json={"count": 1}, headers=AUTH, timeout=10, trust_env=False
        ).json()["participants"][0]
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            try:
                page = browser.new_page(viewport={"width": 1200, "height": 800})
                page.goto(server.url + link["link"], timeout=20_000)
                page.wait_for_selector('body[data-state="ready"]', timeout=20_000)
                assert "Practice task 1 of 16" in page.inner_text("#banner")
                page.keyboard.press("Space")
                page.wait_for_selector('body[data-state="countdown"]', timeout=10_000)
                page.wait_for_selector('body[data-state="recording"]', timeout=10_000)
                time.sleep(1.0)
                page.keyboard.down("ArrowLeft")  # turn left (positive) for 1.5 s, then let go
                time.sleep(1.5)
                page.screenshot(path=tmp_path / "study_app_recording.png")
                page.keyboard.up("ArrowLeft")
                page.wait_for_function(
                    "document.getElementById('banner').textContent.includes('Practice task 2 of 16')", timeout=30_000
                )
                assert page.get_attribute("body", "data-state") == "ready"
                assert "Saved task_01 (1 of 16)" in page.inner_text("#banner")
                assert page.inner_text("#progress") == "1 of 16 tasks done"
                page.screenshot(path=tmp_path / "study_app_ready.png")
            finally:
                browser.close()
    finally:
        server.stop()
    for shot in ("study_app_recording.png", "study_app_ready.png"):
        assert (tmp_path / shot).stat().st_size > 10_000
        _keep(tmp_path / shot)
    with StudyStore.open(db) as store:
        trials = store.trials("mindmeld-calibration")
        ticks = store.ticks("mindmeld-calibration")
    assert trials["task"].tolist() == ["task_01"] and trials["steps"].tolist() == [task_set.tasks[0].rollout.length]
    label = ticks["label"].to_numpy()
    assert len(label) == task_set.tasks[0].rollout.length == 94
    assert label.min() >= 0.0 and label.max() >= 300.0  # only ever turned left, and far
    assert np.all(label[:5] == 0.0) and np.all(label[-20:] == 0.0)  # centred before, back at centre after release
    held = np.flatnonzero(label > 0)
    assert 10 <= held.size <= 40  # 1.5 s held + 0.75 s back at 720 deg/s, at 10 Hz
    np.testing.assert_array_equal(ticks["optimal"], task_set.tasks[0].rollout.optimal_label)


def test_the_experimenter_page_creates_participants_and_shows_their_progress(task_dir, tmp_path):
    playwright = pytest.importorskip("playwright.sync_api")
    server = Server(tmp_path / "study.db", task_dir, 1000.0)
    server.start()
    try:
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            try:
                page = browser.new_page()
                page.goto(server.url + "/experimenter.html", timeout=20_000)
                page.fill("#token", "not-the-token-at-all")
                page.click("#connect")
                page.wait_for_function("document.getElementById('error').textContent.startsWith('401')", timeout=10_000)
                page.fill("#token", AUTH["Authorization"].split()[1])
                page.click("#connect")
                page.fill("#count", "2")
                page.click("#create")
                page.wait_for_selector("#links li >> nth=1", timeout=10_000)
                links = page.eval_on_selector_all("#links a", "as => as.map(a => a.getAttribute('href'))")
                page.wait_for_function("document.querySelectorAll('#rows tr').length === 2", timeout=10_000)
                rows = page.inner_text("#rows")
                conditions = page.eval_on_selector_all("#rows tr", "trs => trs.map(tr => tr.cells[2].textContent)")
                counts = page.inner_text("#conditions")
            finally:
                browser.close()
        assert len(links) == 2 and all(link.startswith("/?token=") and len(link) >= 51 for link in links)
        assert "p001" in rows and "p002" in rows and "0 / 16" in rows and "pending" in rows
        # the calibration protocol gives nobody a condition: the column says so, and no counts line is shown
        assert conditions == ["none", "none"] and counts.strip() == ""
        response = httpx.get(server.url + "/api/participants", headers=AUTH, timeout=10, trust_env=False).json()
        assert [p["participant"] for p in response["participants"]] == ["p001", "p002"]
    finally:
        server.stop()


def _mindmeld_study_server(db, task_dir) -> Server:
    """A started server process of the MIND MELD study protocol on ``db`` (a 3 s practice drive)."""
    server = Server(db, task_dir, 1.0)
    server.args = (*server.args, "--protocol", "mindmeld-study", "--practice-seconds", 3)
    server.start()
    return server


def test_the_experimenter_page_shows_each_participants_condition_and_the_count_per_condition(task_dir, tmp_path):
    """The MIND MELD study: a calibration participant and three test participants, whose counterbalanced orders
    (seed 0: bc,mindmeld,dagger; dagger,bc,mindmeld; bc,dagger,mindmeld) the page shows, with a line of counts."""
    playwright = pytest.importorskip("playwright.sync_api")
    db = tmp_path / "study.db"
    server = _mindmeld_study_server(db, task_dir)
    try:
        for body in ({"count": 1, "group": "calibration"}, {"count": 3, "group": "test"}):
            made = httpx.post(server.url + "/api/participants", json=body, headers=AUTH, timeout=10, trust_env=False)
            assert made.status_code == 201, made.text
        with StudyStore.open(db) as store:  # p002 finished (as a person who took part would have)
            store.begin_participant("mindmeld-study", "p002")
            store.mark_complete("mindmeld-study", "p002")
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            try:
                page = browser.new_page()
                page.goto(server.url + "/experimenter.html", timeout=20_000)
                page.fill("#token", AUTH["Authorization"].split()[1])
                page.click("#connect")
                page.wait_for_function("document.querySelectorAll('#rows tr').length === 4", timeout=10_000)
                cells = page.eval_on_selector_all("#rows tr", "trs => trs.map(tr => tr.cells[2].textContent)")
                counts = page.inner_text("#conditions")
            finally:
                browser.close()
        listing = httpx.get(server.url + "/api/participants", headers=AUTH, timeout=10, trust_env=False).json()
        orders = [p["condition_order"] for p in listing["participants"]]
        assert orders == ["", "bc,mindmeld,dagger", "dagger,bc,mindmeld", "bc,dagger,mindmeld"]
        assert cells == ["none", *orders[1:]]
        assert counts == "bc,dagger,mindmeld 1 · bc,mindmeld,dagger 1 (1 complete) · dagger,bc,mindmeld 1 · none 1"
    finally:
        server.stop()


def test_a_participant_consents_answers_a_questionnaire_drives_and_labels_a_task(task_dir, task_set, tmp_path):
    """The MIND MELD study at real time: consent, demographics, the prior-experience questionnaire (clicked item by
    item), the free practice drive with the keyboard, practice task 1; every answer and both trials are stored."""
    playwright = pytest.importorskip("playwright.sync_api")
    db = tmp_path / "study.db"
    server = Server(db, task_dir, 1.0)
    server.args = (*server.args[:-1], 1, "--protocol", "mindmeld-study", "--practice-seconds", 3)
    server.start()
    study = "mindmeld-study"
    try:
        link = httpx.post(
            server.url + "/api/participants",
            json={"count": 1, "group": "calibration"},
            headers=AUTH,
            timeout=10,
            trust_env=False,
        ).json()["participants"][0]
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            try:
                page = browser.new_page(viewport={"width": 1200, "height": 900})
                page.goto(server.url + link["link"], timeout=20_000)
                page.wait_for_selector("#consent-agree:visible", timeout=30_000)
                assert "pseudonym" in page.inner_text("#consent-text")
                page.click("#consent-agree")
                page.wait_for_selector('#form-items [name="age"]', timeout=10_000)
                page.fill('#form-items [name="age"]', "34")
                page.check('#form-items [name="gender"][value="female"]')
                page.click("#form-submit")
                page.wait_for_selector('#form-items [name="game1"]', timeout=10_000)
                assert page.inner_text("#form-title").startswith("Prior experience")
                page.click("#form-submit")  # nothing answered: the page asks for every item, nothing is sent
                assert "16 left" in page.inner_text("#form-problem")
                items = page.eval_on_selector_all("#form-items fieldset", "fs => fs.map(f => f.dataset.item)")
                for i, item in enumerate(items):
                    page.check(f'#form-items [name="{item}"][value="{1 + i % 5}"]')
                page.evaluate("window.scrollTo(0, 0); document.getElementById('form').scrollTop = 0")
                page.screenshot(path=tmp_path / "study_app_questionnaire.png")
                page.click("#form-submit")
                page.wait_for_selector('body[data-state="ready"]', timeout=10_000)
                assert "Free practice drive" in page.inner_text("#banner")
                page.keyboard.press("Space")
                page.wait_for_selector('body[data-state="recording"]', timeout=10_000)
                page.keyboard.down("ArrowLeft")
                time.sleep(1.0)
                page.keyboard.up("ArrowLeft")
                page.wait_for_function(
                    "document.getElementById('banner').textContent.includes('Practice task 1 of 16')", timeout=30_000
                )
                page.keyboard.press("Space")
                page.wait_for_selector('body[data-state="recording"]', timeout=10_000)
                page.wait_for_function(
                    "document.getElementById('banner').textContent.includes('Practice task 2 of 16')", timeout=30_000
                )
                assert "Saved task_01 (2 of 17)" in page.inner_text("#banner")
            finally:
                browser.close()
    finally:
        server.stop()
    assert (tmp_path / "study_app_questionnaire.png").stat().st_size > 10_000
    _keep(tmp_path / "study_app_questionnaire.png")
    with StudyStore.open(db) as store:
        surveys = store.surveys(study)
        trials = store.trials(study)
        ticks = store.ticks(study)
        events = store.events(study)
    demographics = surveys[surveys["instrument"] == "demographics"].set_index("item")["response"].to_dict()
    assert demographics == {"age": "34", "gender": "female"}
    prior = surveys[surveys["instrument"] == "prior_experience"].set_index("item")["value"]
    assert len(prior) == 16 and prior[items].tolist() == [float(1 + i % 5) for i in range(16)]
    assert events["kind"].tolist().count("consent") == 1
    assert sorted(trials["task"]) == ["practice_drive", "task_01"]
    drive = ticks[ticks["task"] == "practice_drive"]["label"].to_numpy()
    assert len(drive) == 30 and drive.max() >= 200.0 and drive[0] == 0.0  # 3 s at 10 Hz; the left arrow held 1 s
    assert len(ticks[ticks["task"] == "task_01"]) == 94


def test_a_double_click_sends_answers_once_and_0_participants_are_refused_with_a_message(task_dir, tmp_path):
    """The experimenter page refuses 0 participants with a message that stays (and asks the server nothing); the
    participant's double click on Continue sends the demographics once; no request of either page gets a 4xx.
    (Headless Chromium asks for no icon: test_every_page_names_an_icon_the_server_serves checks it.)"""
    playwright = pytest.importorskip("playwright.sync_api")
    db = tmp_path / "study.db"
    server = _mindmeld_study_server(db, task_dir)
    try:
        link = httpx.post(server.url + "/api/participants", json={"count": 1, "group": "calibration"}, headers=AUTH,
                          timeout=10, trust_env=False).json()["participants"][0]  # fmt: skip
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            try:
                page = browser.new_page()
                refused, posts, sent = [], [], []
                page.on("response", lambda r: refused.append((r.status, r.url)) if r.status >= 400 else None)
                page.on("request", lambda r: posts.append(r.url) if r.method == "POST" else None)
                page.on("websocket", lambda ws: ws.on("framesent", lambda frame: sent.append(frame)))
                page.goto(server.url + "/experimenter.html", timeout=20_000)
                page.fill("#token", AUTH["Authorization"].split()[1])
                with page.expect_response(lambda r: r.url.endswith("/api/participants"), timeout=10_000):
                    page.click("#connect")
                page.fill("#count", "0")
                page.click("#create")
                said = page.inner_text("#create-error")
                with page.expect_response(lambda r: r.url.endswith("/api/participants"), timeout=10_000):
                    page.click("#connect")  # a refresh of the progress table: the message stays
                page.wait_for_function("document.getElementById('study').textContent.length > 0", timeout=10_000)
                said_after = page.inner_text("#create-error")
                page.goto(server.url + link["link"], timeout=20_000)
                page.wait_for_selector("#consent-agree:visible", timeout=30_000)
                page.click("#consent-agree")
                page.wait_for_selector('#form-items [name="age"]', timeout=10_000)
                page.fill('#form-items [name="age"]', "29")
                page.check('#form-items [name="gender"][value="male"]')
                # a double click before the server's reply (a slow server): two clicks in one task of the page
                page.evaluate("() => { const b = document.getElementById('form-submit'); b.click(); b.click(); }")
                page.wait_for_selector('#form-items [name="game1"]', timeout=10_000)
                assert page.is_enabled("#form-submit")  # the next form's Continue works again
                # (a second answer would have been sent at the second click, before the first had even left)
            finally:
                browser.close()
    finally:
        server.stop()
    assert "from 1 to 200" in said and said_after == said and posts == []
    answers = [frame for frame in sent if '"answers"' in frame]
    assert len(answers) == 1 and '"demographics"' in answers[0]
    assert refused == []
    with StudyStore.open(db) as store:
        surveys = store.surveys("mindmeld-study")
    assert surveys.set_index("item")["response"].to_dict() == {"age": "29", "gender": "male"}
