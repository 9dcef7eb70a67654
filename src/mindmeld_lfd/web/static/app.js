// The participant's page: one socket to the server, which steps the trial; we draw it and send the wheel.
"use strict";
const CAR = { length: 4.0, width: 1.8, rearOverhang: 0.75 };  // mindmeld_lfd.sim.car.CarConfig defaults, m
const $ = (id) => document.getElementById(id);
const token = new URLSearchParams(location.search).get("token");
const input = new WheelInput();
input.attachMousePad($("mouse-pad"));
let socket = null, scene = null, car = null, trail = [], robotWheel = 0, trial = null, countdownEnd = 0;
let finished = false, attempts = 0, lastSaved = "";

function setState(state, text) { document.body.dataset.state = state; $("banner").textContent = text; }
function send(message) { if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message)); }

document.querySelectorAll('input[name="device"]').forEach((radio) => radio.addEventListener("change", () => {
  input.device = radio.value; document.body.dataset.device = radio.value; radio.blur();
}));
function start() {
  if (document.body.dataset.state !== "ready") return;
  $("start").disabled = true; send({ type: "start" });
  setState("waiting", "Starting…");
}
$("start").addEventListener("click", start);
addEventListener("keydown", (e) => { if (e.code === "Space") { e.preventDefault(); start(); } });

function connect() {
  if (!token) { setState("closed", "This page needs the link you were given (it ends in ?token=…)."); return; }
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws?token=" + encodeURIComponent(token);
  socket = new WebSocket(url);
  socket.onopen = () => { attempts = 0; };
  socket.onmessage = (event) => handle(JSON.parse(event.data));
  socket.onclose = (event) => {
    socket = null;
    if (finished || event.code === 1000) return;
    if (event.code === 4401) { setState("closed", "This link is not valid (any more). Ask the experimenter for a new one."); return; }
    if (event.code === 4409) { setState("closed", "This session was opened in another window."); return; }
    attempts += 1;
    setState("reconnecting", "Connection lost (" + (event.reason || event.code) + "). Reconnecting… the task in progress will restart.");
    setTimeout(connect, Math.min(5000, 500 * attempts));
  };
}

// ---- forms: consent and questionnaires (the items come from the server, from the analysis layer's item file)
let form = null;
function showForm(kind) {
  $("form").hidden = false; $("scene").hidden = true; $("start").disabled = true; $("form-submit").disabled = false;
  $("form-submit").hidden = kind !== "survey";
  $("consent-agree").hidden = $("consent-decline").hidden = $("consent-text").hidden = kind !== "consent";
}
function hideForm() { $("form").hidden = true; $("scene").hidden = false; form = null; }
function showConsent(m) {
  form = { kind: "consent" }; showForm("consent");
  $("form-title").textContent = "Consent"; $("form-anchors").textContent = ""; $("form-problem").textContent = "";
  $("form-items").replaceChildren(); $("consent-text").textContent = m.text;
  setState("form", "Please read and answer.");
}
$("consent-agree").addEventListener("click", () => { send({ type: "consent", agree: true }); hideForm(); });
$("consent-decline").addEventListener("click", () => { send({ type: "consent", agree: false }); hideForm(); });
function showSurvey(m) {
  const q = m.questionnaire; form = { kind: "survey", q };
  showForm("survey");
  $("form-title").textContent = q.title; $("form-anchors").textContent = q.anchors;
  $("form-problem").textContent = m.problem || "";
  const items = q.items.map((item, i) => {
    const row = document.createElement("fieldset"); row.className = "item"; row.dataset.item = item.id;
    const legend = document.createElement("legend"); legend.textContent = (i + 1) + ". " + item.text; row.append(legend);
    if (item.kind === "choice") {
      for (const c of item.choices) {
        const label = document.createElement("label"), radio = document.createElement("input");
        radio.type = "radio"; radio.name = item.id; radio.value = c; label.append(radio, " " + c); row.append(label);
      }
    } else if (item.kind === "number") {
      const box = document.createElement("input");
      box.type = "number"; box.name = item.id; box.min = item.min; box.max = item.max; box.step = 1; row.append(box);
    } else {
      for (let v = q.min; v <= q.max; v += q.step) {
        const label = document.createElement("label"), radio = document.createElement("input");
        radio.type = "radio"; radio.name = item.id; radio.value = v; label.className = "point";
        label.append(radio, " " + v); row.append(label);
      }
    }
    return row;
  });
  $("form-items").replaceChildren(...items);
  setState("form", "Questionnaire: " + q.title);
}
$("form").addEventListener("submit", (e) => {
  e.preventDefault();
  if (!form || form.kind !== "survey") return;
  const answers = {}, missing = [];
  for (const item of form.q.items) {
    const checked = document.querySelector('#form-items [name="' + item.id + '"]' + (item.kind === "number" ? "" : ":checked"));
    if (!checked || checked.value === "") { missing.push(item.id); continue; }
    answers[item.id] = item.kind === "choice" ? checked.value : Number(checked.value);
  }
  if (missing.length) { $("form-problem").textContent = "Please answer every item (" + missing.length + " left)."; return; }
  if (form.sent) return;  // a double click: the answers are on their way once
  form.sent = true; $("form-submit").disabled = true;  // enabled again with the next form (or this one, refused)
  send({ type: "answers", instrument: form.q.instrument, answers });
  $("form-problem").textContent = "Sending…";
});

const DRIVING = (name) => name === "practice_drive" || name.startsWith("demonstration");
function handle(m) {
  if (m.type === "hello") {
    $("who").textContent = "participant " + m.participant;
    $("progress").textContent = m.progress.done + " of " + m.progress.total + " tasks done";
    setState("waiting", "Connected.");
  } else if (m.type === "trial") {
    trial = m; scene = m.scene; car = null; trail = []; hideForm();
    const what = DRIVING(m.task) ? (m.task === "practice_drive" ? "Free practice drive: you drive" : "Demonstration: you drive")
      : m.mode === "replay" ? (m.practice ? "Practice task " : "Task ") + (m.index + 1) + " of " + m.total
      : "The robot drives, you correct it";
    const label = m.mode === "replay" ? what : what + " (" + m.task + ")";
    setState("ready", lastSaved + label + " — press Space or click Start when you are ready.");
    $("start").disabled = false;
  } else if (m.type === "countdown") {
    countdownEnd = performance.now() + m.seconds * 1000;
    setState("countdown", "Get ready…");
  } else if (m.type === "tick") {
    if (document.body.dataset.state !== "recording") {
      setState("recording", trial && DRIVING(trial.task) ? "RECORDING — you are driving" : "RECORDING — steer as you think the robot should");
    }
    car = m; robotWheel = m.wheel; trail.push([m.x, m.y]);
    send({ type: "wheel", wheel: input.wheel, tick: m.tick });
  } else if (m.type === "trial_end") {
    setState("waiting", "Trial over, saving…");
  } else if (m.type === "saved") {
    $("progress").textContent = m.progress.done + " of " + m.progress.total + " tasks done";
    lastSaved = "Saved " + m.task + " (" + m.progress.done + " of " + m.progress.total + "). ";
    setState("saved", lastSaved);
  } else if (m.type === "consent_form") {
    showConsent(m);
  } else if (m.type === "survey") {
    showSurvey(m);
  } else if (m.type === "survey_saved") {
    hideForm(); lastSaved = "Answers saved. "; setState("saved", lastSaved);
  } else if (m.type === "feedback") {
    // Reciprocal MIND MELD: the robot's feedback after a round, shown and spoken
    $("feedback").hidden = false;
    $("feedback-text").textContent = m.text === null ? "(nothing)" : m.text;
    if (m.text && m.speak && "speechSynthesis" in window) {
      speechSynthesis.cancel(); speechSynthesis.speak(new SpeechSynthesisUtterance(m.text));
    }
  } else if (m.type === "notice") {
    setState(m.step === "training" ? "training" : "waiting", m.text);
  } else if (m.type === "complete") {
    finished = true;
    hideForm(); setState("complete", "All tasks are done. Thank you!");
  }
}

function drawScene() {
  const canvas = $("scene"), g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!scene) return;
  const s = Math.min(canvas.width / scene.width, canvas.height / scene.height);
  g.save(); g.translate(0, canvas.height); g.scale(s, -s);  // metres, y up
  g.fillStyle = "#fafafa"; g.fillRect(0, 0, scene.width, scene.height);
  g.fillStyle = "#546e7a";
  for (const c of scene.circles) { g.beginPath(); g.arc(c.x, c.y, c.radius, 0, 2 * Math.PI); g.fill(); }
  for (const b of scene.boxes) g.fillRect(b.x_min, b.y_min, b.x_max - b.x_min, b.y_max - b.y_min);
  g.fillStyle = "#ff6d00"; g.beginPath(); g.arc(scene.goal.x, scene.goal.y, scene.goal.radius, 0, 2 * Math.PI); g.fill();
  if (trail.length > 1) {
    g.strokeStyle = "#90caf9"; g.lineWidth = 0.25; g.beginPath(); g.moveTo(trail[0][0], trail[0][1]);
    for (const p of trail) g.lineTo(p[0], p[1]);
    g.stroke();
  }
  const pose = car ? [car.x, car.y, car.heading] : [scene.start.x, scene.start.y, scene.start.heading];
  g.translate(pose[0], pose[1]); g.rotate(pose[2]);
  g.fillStyle = "#1565c0"; g.fillRect(-CAR.rearOverhang, -CAR.width / 2, CAR.length, CAR.width);
  g.fillStyle = "#fff"; g.fillRect(CAR.length - CAR.rearOverhang - 0.6, -CAR.width / 2 + 0.2, 0.4, CAR.width - 0.4);
  g.restore();
}

function frame() {
  const wheel = input.update();
  if (document.body.dataset.state === "countdown") {
    const left = Math.max(0, (countdownEnd - performance.now()) / 1000);
    $("banner").textContent = left > 0 ? "Recording starts in " + Math.ceil(left) + "…" : "Recording starts now";
  }
  drawScene();
  drawDial($("robot-dial"), robotWheel, "#1565c0");
  drawDial($("person-dial"), wheel, "#d50000");
  $("robot-value").textContent = Math.round(robotWheel) + "°";
  $("person-value").textContent = Math.round(wheel) + "°";
  requestAnimationFrame(frame);
}
document.body.dataset.device = "keyboard";
connect();
requestAnimationFrame(frame);
