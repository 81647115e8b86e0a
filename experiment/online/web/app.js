// The online session: the lab's procedure (experiment/session.py) as a jsPsych 8 timeline.
//
// browser and screen check -> full screen -> instructions (or "welcome back") -> practice
// trials -> main trials (a break every N) -> debrief questions -> end. Each trial: the ready
// screen ("Get ready ...", until the clip is in memory and at least READY_S), the clip
// (every presented frame logged with requestVideoFrameCallback), "watch again?" (any number
// of times), the forced choice A/B,
// the two grades 0..12. The trial order is the lab's (design.js). Every finished trial is
// kept in localStorage and sent at once; it leaves localStorage when the server confirms it,
// and a reload resumes after the last trial done.
(function () {
"use strict";
const CFG = window.VRC_CONFIG;
const T = CFG.texts;
const NP = window.VRC_NP;
const params = new URLSearchParams(window.location.search);
const T0 = performance.now();                   // this run's start (clip_onset_s is from here)
let jsPsych = null;

// --- small helpers ---------------------------------------------------------------------------
const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;",
                                                            '"': "&quot;", "'": "&#39;" }[c]));
const html = (s) => esc(s).replace(/\n/g, "<br>");
const fmt = (s, vals) => String(s).replace(/\{(\w+)\}/g, (m, k) => (k in vals ? vals[k] : m));
const utc = (ms) => new Date(ms === undefined ? Date.now() : ms).toISOString();
const perfToUtc = (t) => utc(performance.timeOrigin + t);
const secs = (ms) => (ms / 1000).toFixed(4);
let screenCounter = 0;
function announce(kind, info) {
  // what is on screen now, for the simulated participant and the tests
  screenCounter += 1;
  window.VRC_SCREEN = { kind, id: screenCounter, info: info || {} };
  document.body.dataset.screen = kind;
}
function onKeys(handler) {
  // a keydown handler for the current screen only (removed when the screen ends)
  const h = (e) => handler(e);
  document.addEventListener("keydown", h);
  return () => document.removeEventListener("keydown", h);
}
function status(text, bad) {
  const el = document.getElementById("vrc-status");
  if (el) {
    el.textContent = text || "";
    el.classList.toggle("bad", !!bad);
  }
}

// --- participant and options -----------------------------------------------------------------
const ID_SOURCES = ["participant", "PROLIFIC_PID"];
let pidSource = ID_SOURCES.find((k) => params.get(k));
let participant = pidSource ? params.get(pidSource) : null;
const simulate = params.get("simulate") === "1";
const speed = simulate ? Math.min(Math.max(Number(params.get("speed") || 1), 0.1), 16) : 1;
const simSeed = Number(params.get("sim_seed") || CFG.sim.seed);

function fatal(text) {
  document.body.innerHTML = `<div class="vrc-fatal">${html(text)}</div>`;
  announce("error", { text });
}

// --- data: localStorage first, then the server (or JATOS) ------------------------------------
const storeKey = () => `vrc-online:${CFG.site_id}:${participant}`;
function loadState() {
  try {
    const s = JSON.parse(localStorage.getItem(storeKey()) || "null");
    if (s && typeof s === "object") return s;
  } catch (e) { /* a damaged entry: start from the server's state */ }
  return { pending: {}, confirmed: [], debrief: null, debrief_confirmed: false, runs: 0, secret: null };
}
function newSecret() {
  // JATOS: no server answers the page, so the page makes the session's secret (256 bits)
  const b = new Uint8Array(32);
  crypto.getRandomValues(b);
  return Array.from(b, (x) => x.toString(16).padStart(2, "0")).join("");
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
let state = null;
function saveState() {
  try {
    localStorage.setItem(storeKey(), JSON.stringify(state));
  } catch (e) {
    status(T.online.storage_failed, true);
  }
}

async function post(kind, body) {
  if (CFG.mode === "jatos") {
    await window.jatos.appendResultData(JSON.stringify({ kind, body: { ...body, secret: state.secret } }) + "\n");
    return { ok: true };
  }
  const headers = { "Content-Type": "application/json" };
  if (state.secret) headers[CFG.secret_header] = state.secret;      // only this browser has it
  const res = await fetch(`api/${kind}`, { method: "POST", headers, body: JSON.stringify(body) });
  let answer = {};
  try { answer = await res.json(); } catch (e) { /* not JSON */ }
  if (!res.ok) {
    const err = new Error(answer.error || `HTTP ${res.status}`);
    err.permanent = res.status >= 400 && res.status < 500;
    err.reason = answer.reason || null;
    throw err;
  }
  if (answer.secret) {               // the session is this browser's from now on
    state.secret = answer.secret;
    saveState();
  }
  return answer;
}

let sessionPosted = null;          // promise: the run is registered with the server

async function postUntilDone(kind, body) {
  // retried while the server cannot be reached (or fails); a 4xx refusal rejects
  let wait = 1000;
  for (;;) {
    try {
      return await post(kind, body);
    } catch (e) {
      if (e.permanent) throw e;
      status(T.online.retrying, true);
      await new Promise((r) => setTimeout(r, wait));
      wait = Math.min(wait * 2, 8000);
    }
  }
}
let sending = false;
const refused = new Set();         // posts the server refused for good (shown, kept in storage)

function nextPost() {
  // the oldest pending trial first, so that trials.csv stays in trial order; then the debrief
  const nums = Object.keys(state.pending).map(Number).filter((n) => !refused.has(`trial-${n}`));
  if (nums.length) {
    const n = Math.min(...nums);
    return { kind: "trial", key: `trial-${n}`, body: state.pending[n] };
  }
  if (state.debrief && !state.debrief_confirmed && !refused.has("debrief")) {
    return { kind: "debrief", key: "debrief", body: state.debrief };
  }
  return null;
}

async function flush() {
  // one post at a time, each sent until the server confirms it (or refuses it with a 4xx)
  if (sending) return;
  sending = true;
  try {
    for (let item = nextPost(); item; item = nextPost()) {
      try {
        if (sessionPosted) await sessionPosted;
        await postUntilDone(item.kind, item.body);
      } catch (e) {
        refused.add(item.key);
        status(e.reason ? T.online.open_elsewhere : `${T.online.refused}: ${e.message}`, true);
      }
      if (refused.has(item.key)) continue;
      if (item.kind === "trial") {
        delete state.pending[item.body.trial];
        if (!state.confirmed.includes(item.body.trial)) state.confirmed.push(item.body.trial);
      } else {
        state.debrief_confirmed = true;
      }
      saveState();
      status(Object.keys(state.pending).length ? T.online.saving : "");
    }
  } finally {
    sending = false;
  }
  maybeFinish();
}

let finished = false;
let finishSent = false;
function maybeFinish() {
  if (!finished || finishSent || sending || Object.keys(state.pending).length || !state.debrief_confirmed) return;
  finishSent = true;
  const body = { participant, run: state.runs, status: "complete", end_utc: utc(),
                 n_confirmed: state.confirmed.length };
  const go = () => post("finish", body).then(() => {
    status(T.online.saved);
    if (CFG.mode === "jatos") window.jatos.endStudy(true);      // JATOS' end page or redirect
    else if (CFG.completion_url) window.location.href = CFG.completion_url;
  }).catch((e) => {
    if (!e.permanent) setTimeout(go, 2000); else status(`${T.online.refused}: ${e.message}`, true);
  });
  go();
}

// --- the browser ---------------------------------------------------------------------------
let refreshHz = null;
const screenInfo = () => `${screen.width}x${screen.height}@${window.devicePixelRatio || 1}`;
const windowInfo = () => `${window.innerWidth}x${window.innerHeight}`;

// --- screens ---------------------------------------------------------------------------------
function textScreen(kind, text, minS) {
  let off = null;
  return {
    type: jsPsychHtmlButtonResponse,
    stimulus: () => `<div class="vrc-text">${html(typeof text === "function" ? text() : text)}</div>`,
    choices: [T.continue_button],
    button_html: (c) => `<button class="jspsych-btn vrc-btn" id="vrc-btn-continue">${esc(c)}</button>`,
    enable_button_after: Math.round(1000 * (minS === undefined ? 0.5 : minS) / speed),
    data: { vrc: kind },
    on_load: function () {
      announce(kind);
      off = onKeys((e) => {
        if (e.key === " ") {
          e.preventDefault();
          const b = document.getElementById("vrc-btn-continue");
          if (b && !b.disabled) b.click();
        }
      });
    },
    on_finish: () => { if (off) off(); },
  };
}

// --- clips: fetched whole into memory before their trial (jsPsych's video buffer) ----------
const loading = {};
function fetchClip(file) {
  // resolves once the clip is in memory; retried until it is (a lost connection is survived)
  const buffers = jsPsych.pluginAPI.video_buffers;
  if (buffers[file]) return Promise.resolve();
  if (!loading[file]) {
    loading[file] = new Promise((resolve) => {
      let wait = 1000;
      const attempt = () => {
        fetch(file).then((res) => {
          if (!res.ok) throw new Error(`HTTP ${res.status}`);
          return res.blob();
        }).then((blob) => {
          buffers[file] = URL.createObjectURL(blob);
          delete loading[file];
          status(Object.keys(state.pending).length ? T.online.saving : "");
          resolve();
        }).catch(() => {
          status(T.online.load_retrying, true);
          setTimeout(attempt, wait);
          wait = Math.min(wait * 2, 10000);
        });
      };
      attempt();
    });
  }
  return loading[file];
}
function freeClip(file) {
  const buffers = jsPsych.pluginAPI.video_buffers;
  if (buffers[file]) {
    URL.revokeObjectURL(buffers[file]);
    delete buffers[file];
  }
}

// "Get ready ..." for READY_S and until the trial's clips are loaded (the lab loads them
// before the ready screen); the next trial's clip is fetched meanwhile. ``files`` and ``next``
// are functions (the trial of an adaptive procedure is known only when it starts).
function readyScreen(cur, readyHtml, files, next) {
  return {
    type: jsPsychHtmlKeyboardResponse,
    stimulus: readyHtml,
    choices: "NO_KEYS",
    data: { vrc: "ready" },
    on_start: () => { cur.start_utc = utc(); cur.start = performance.now(); },
    on_load: () => {
      announce("ready", { trial: cur.trial });
      const shown = performance.now();
      Promise.all(files().map(fetchClip)).then(() => {
        const left = 1000 * CFG.ready_s / speed - (performance.now() - shown);
        jsPsych.pluginAPI.setTimeout(() => jsPsych.finishTrial({ vrc: "ready" }), Math.max(0, left));
        const n = next();
        if (n) fetchClip(n);
      });
    },
  };
}

// One viewing of a clip, every presented frame logged (requestVideoFrameCallback) and the
// screen refreshes counted; ``file`` is a function of the viewing.
function clipScreen(cur, file) {
  return {
    type: jsPsychVideoKeyboardResponse,
    stimulus: () => [file()],
    choices: "NO_KEYS",
    trial_ends_after_video: true,
    autoplay: true,
    rate: speed,
    width: 0,                      // the plugin's default "" warns; CSS sizes the clip
    height: 0,
    data: { vrc: "clip" },
    on_load: function () {
      const viewing = cur.viewings.length;
      const log = { viewing, t_load: performance.now(), frames: [], refreshes: 0, done: false,
                    error: null, lastRefresh: null, maxRefreshGap: 0 };
      cur.viewings.push(log);
      announce("clip", { trial: cur.trial, viewing });
      const video = document.getElementById("jspsych-video-keyboard-response-stimulus");
      video.muted = true;
      video.playsInline = true;
      video.onerror = () => {
        log.error = (video.error && video.error.message) || "the video could not be played";
        jsPsych.finishTrial({ error: log.error });
      };
      const onFrame = (now, meta) => {
        if (log.done) return;
        log.frames.push([meta.expectedDisplayTime, meta.mediaTime, meta.presentedFrames, now]);
        video.requestVideoFrameCallback(onFrame);
      };
      video.requestVideoFrameCallback(onFrame);
      // screen refreshes while the clip plays (the lab's "flips")
      const onRefresh = (t) => {
        if (log.done) return;
        if (log.frames.length) {
          log.refreshes += 1;
          if (log.lastRefresh !== null) log.maxRefreshGap = Math.max(log.maxRefreshGap, t - log.lastRefresh);
          log.lastRefresh = t;
        }
        requestAnimationFrame(onRefresh);
      };
      requestAnimationFrame(onRefresh);
    },
    on_finish: () => { cur.viewings[cur.viewings.length - 1].done = true; },
  };
}

// "Watch the clip again?" (R / Space or the buttons), up to max_reviews times.
function reviewScreen(cur) {
  const trial = cur.trial;
  let off = null;
  return {
    type: jsPsychHtmlButtonResponse,
    stimulus: () => `<div class="vrc-text">${html(T.review)}</div>`,
    choices: () => (CFG.max_reviews === null || cur.reviews < CFG.max_reviews
      ? [T.again_button, T.continue_button] : [T.continue_button]),
    button_html: (c) => `<button class="jspsych-btn vrc-btn" id="vrc-btn-${c === T.again_button ? "again" : "continue"}">${esc(c)}</button>`,
    prompt: `<p class="vrc-hint">${html(T.review_hint)}</p>`,
    data: { vrc: "review" },
    on_load: function () {
      cur.reviewAllowed = CFG.max_reviews === null || cur.reviews < CFG.max_reviews;
      announce("review", { trial, reviews: cur.reviews });
      off = onKeys((e) => {
        const id = e.key === "r" || e.key === "R" ? "vrc-btn-again"
          : (e.key === " " || e.key === "Enter") ? "vrc-btn-continue" : null;
        const b = id && document.getElementById(id);
        if (b && !b.disabled) { e.preventDefault(); b.click(); }
      });
    },
    on_finish: function (data) {
      if (off) off();
      const again = cur.reviewAllowed && data.response === 0;
      data.again = again;
      if (again) cur.reviews += 1;
    },
  };
}

// The forced choice A / B (the keys or a click on the team).
function teamChoice(cur) {
  const trial = cur.trial;
  let off = null;
  const teamButton = (t) => {
    const label = `${T[`team_${t.toLowerCase()}`]}<br><span class="vrc-role">${esc(CFG[`role_${t.toLowerCase()}`])}</span>`;
    return `<button class="jspsych-btn vrc-team" id="vrc-team-${t}" style="background:${CFG.colours[t]}">${label}</button>`;
  };
  return {
    type: jsPsychHtmlButtonResponse,
    stimulus: `<div class="vrc-text">${html(T.choice)}</div>`,
    choices: ["A", "B"],
    button_html: (c) => teamButton(c),
    prompt: `<p class="vrc-hint">${html(T.choice_hint)}</p>`,
    data: { vrc: "choice" },
    on_load: function () {
      announce("choice", { trial });
      cur.choiceDevice = "mouse";
      off = onKeys((e) => {
        const k = e.key.toLowerCase();
        if (k === "a" || k === "b") {
          const b = document.getElementById(`vrc-team-${k.toUpperCase()}`);
          if (b && !b.disabled) { cur.choiceDevice = "keys"; b.click(); }
        }
      });
    },
    on_finish: function (data) {
      if (off) off();
      cur.choice = data.response === 0 ? "A" : "B";
      cur.rtChoice = data.rt;
    },
  };
}

// A team's grade on the slider (the mouse, or the arrows: the first press puts the marker
// mid-scale; Return or OK confirms, once a grade is set).
function gradeScreen(cur, team) {
  const trial = cur.trial;
  let off = null;
  const labels = [];
  for (let g = CFG.grade_min; g <= CFG.grade_max; g++) labels.push(String(g));
  return {
    type: jsPsychHtmlSliderResponse,
    stimulus: `<div class="vrc-swatch" style="background:${CFG.colours[team]}"></div>` +
              `<div class="vrc-text">${html(CFG[`grade_text_${team.toLowerCase()}`])}</div>`,
    labels,
    min: CFG.grade_min,
    max: CFG.grade_max,
    step: 1,
    slider_start: Math.floor((CFG.grade_min + CFG.grade_max) / 2),
    slider_width: 720,
    require_movement: true,
    button_label: T.ok_button,
    prompt: `<div class="vrc-anchors"><span>${html(T.anchor_low)}</span><span>${html(T.anchor_high)}</span></div>` +
            `<p class="vrc-hint">${html(T.grade_hint)}</p>`,
    data: { vrc: `grade_${team.toLowerCase()}` },
    on_load: function () {
      announce(`grade_${team.toLowerCase()}`, { trial, team });
      const slider = document.getElementById("jspsych-html-slider-response-response");
      const ok = document.getElementById("jspsych-html-slider-response-next");
      slider.classList.add("vrc-unset");
      const g = { value: null, device: null };
      cur[`grade${team}`] = g;
      const set = (v, device) => {
        g.value = v;
        g.device = device;
        slider.value = String(v);
        slider.classList.remove("vrc-unset");
        ok.disabled = false;
      };
      const byMouse = () => set(slider.valueAsNumber, "mouse");
      slider.addEventListener("input", byMouse);
      slider.addEventListener("change", byMouse);
      slider.addEventListener("mousedown", () => setTimeout(byMouse, 0));
      const mid = Math.floor((CFG.grade_min + CFG.grade_max) / 2);
      off = onKeys((e) => {
        if (e.key === "ArrowLeft" || e.key === "ArrowRight") {
          e.preventDefault();
          const step = e.key === "ArrowLeft" ? -1 : 1;
          set(g.value === null ? mid : Math.min(Math.max(g.value + step, CFG.grade_min), CFG.grade_max), "keys");
        } else if (e.key === "Enter" && g.value !== null) {
          e.preventDefault();
          ok.click();
        }
      });
    },
    on_finish: function (data) {
      if (off) off();
      const g = cur[`grade${team}`];
      g.rt = data.rt;
      g.value = data.response;
    },
  };
}

function trialBlock(trial, nPhase, nextFile) {
  const cur = { trial, reviews: 0, viewings: [], start_utc: null, start: 0 };
  const progress = fmt(T[`progress_${trial.phase}`], { n: trial.phase_trial, total: nPhase });
  const readyHtml = `<div class="vrc-text">${html(T.ready)}</div><div class="vrc-progress">${html(progress)}</div>`;
  const ready = readyScreen(cur, readyHtml, () => [trial.file], () => nextFile);
  const clip = clipScreen(cur, () => trial.file);
  const review = reviewScreen(cur);
  const viewingLoop = {
    timeline: [clip, review],
    loop_function: (data) => {
      const last = data.values().filter((d) => d.vrc === "review").pop();
      return !!(last && last.again);
    },
  };
  const choice = teamChoice(cur);
  const gradeA = gradeScreen(cur, "A");
  const gradeB = gradeScreen(cur, "B");
  const oldFinish = gradeB.on_finish;
  gradeB.on_finish = function (data) {
    oldFinish.call(this, data);
    record(trial, cur);
    if (nextFile !== trial.file) freeClip(trial.file);
  };
  return { timeline: [ready, viewingLoop, choice, gradeA, gradeB] };
}

function viewingStats(trial, log) {
  const f = log ? log.frames : [];
  const shown = new Set(f.map((r) => Math.round(r[1] * trial.fps))).size;
  let gap = 0;
  for (let i = 1; i < f.length; i++) gap = Math.max(gap, f[i][0] - f[i - 1][0]);
  return {
    shown,
    onset: f.length ? f[0][0] : NaN,
    duration: f.length ? f[f.length - 1][0] - f[0][0] : 0,
    latency: f.length ? f[0][0] - log.t_load : NaN,
    presented: f.length ? f[f.length - 1][2] - f[0][2] + 1 : 0,
    gap,
    refreshes: log ? log.refreshes : 0,
    maxRefreshGap: log ? log.maxRefreshGap : 0,
  };
}

// The presentation fields of a trial's post (``test``: the viewing whose frames the row
// describes) and the frame log of every viewing.
function presentation(trial, cur, test) {
  const first = viewingStats(trial, cur.viewings[test || 0]);
  const frames = [];
  for (const v of cur.viewings) {
    const f = v.frames;
    f.forEach((r, i) => {
      frames.push([v.viewing, i, +((r[0] - f[0][0]) / 1000).toFixed(6), +r[1].toFixed(6), r[2],
                   +((r[3] - f[0][3]) / 1000).toFixed(6)]);
    });
  }
  return {
    participant, run: state.runs, trial: trial.trial, phase: trial.phase, phase_trial: trial.phase_trial,
    sequence_id: trial.sequence_id, condition: trial.condition, stimulus_file: trial.stimulus_file,
    stimulus_sha256: trial.sha256,
    clip_onset_s: secs(first.onset - T0), clip_onset_utc: isNaN(first.onset) ? "" : perfToUtc(first.onset),
    clip_duration_s: secs(first.duration), clip_start_latency_ms: isNaN(first.latency) ? "" : first.latency.toFixed(1),
    frames_expected: trial.frames, frames_shown: first.shown, flips: first.refreshes,
    presented_frames: first.presented, longest_gap_ms: first.gap.toFixed(1),
    max_flip_interval_ms: first.maxRefreshGap.toFixed(3),
    video_error: cur.viewings.map((v) => v.error).filter((e) => e).join("; "),
    trial_start_utc: cur.start_utc, trial_end_utc: utc(), simulated: simulate ? 1 : 0, speed,
    interruptions: 0, user_agent: navigator.userAgent, screen: screenInfo(), window: windowInfo(),
    refresh_estimate_hz: refreshHz, frames,
  };
}

function store(body) {
  state.pending[body.trial] = body;               // kept until the server confirms it
  saveState();
  status(T.online.saving);
  flush();
}

function record(trial, cur) {
  store({
    ...presentation(trial, cur, 0),
    choice: cur.choice, grade_a: cur.gradeA.value, grade_b: cur.gradeB.value, reviews: cur.reviews,
    rt_choice_s: secs(cur.rtChoice), rt_grade_a_s: secs(cur.gradeA.rt), rt_grade_b_s: secs(cur.gradeB.rt),
    device_choice: cur.choiceDevice, device_grade_a: cur.gradeA.device, device_grade_b: cur.gradeB.device,
  });
}

// --- the whole session -----------------------------------------------------------------------
function waitScreen(kind, text) {
  // a message in place of the session, until the page can go on by itself
  document.getElementById("vrc-display").innerHTML = `<div class="vrc-text" id="vrc-wait">${html(text)}</div>`;
  announce(kind);
}
async function serverState() {
  // the server's confirmed trials; while the session is open in another browser or device
  // (this page has not its secret), says so and asks again until it is released
  if (CFG.mode !== "server") return null;
  for (let told = false; ; told = true) {
    try {
      const headers = state.secret ? { [CFG.secret_header]: state.secret } : {};
      const res = await fetch(`api/state?participant=${encodeURIComponent(participant)}`, { headers });
      let answer = null;
      try { answer = await res.json(); } catch (e) { /* not JSON */ }
      if (res.status === 403 && answer && answer.reason === "open_elsewhere") {
        if (!told) waitScreen("open_elsewhere", T.online.open_elsewhere);
        await sleep(2000);
        continue;
      }
      if (told) document.getElementById("vrc-display").innerHTML = "";
      return res.ok ? answer : null;
    } catch (e) {
      return null;
    }
  }
}
async function holdTab() {
  // one tab of this browser at a time (they share the secret): a second tab waits until the
  // first is closed (Web Locks; the lock ends with the page)
  if (!navigator.locks) return;
  const name = `vrc-online:${CFG.site_id}:${participant}`;
  let told = false;
  await new Promise((resolve) => {
    navigator.locks.request(name, { ifAvailable: true }, (lock) => {
      if (lock) { resolve(); return new Promise(() => {}); }       // held while the page lives
      waitScreen("open_other_tab", T.online.open_other_tab);
      told = true;
      navigator.locks.request(name, () => { resolve(); return new Promise(() => {}); });
      return null;
    });
  });
  if (told) document.getElementById("vrc-display").innerHTML = "";
}

// The page's own state and the server's: which trials are done (and, for a 2ifc or yesno
// study, their answers), this page load counted as a run.
async function loadAll() {
  state = loadState();
  if (CFG.mode === "jatos" && !state.secret) {
    state.secret = newSecret();
    saveState();
  }
  await holdTab();
  const srv = await serverState();
  if (srv && Array.isArray(srv.confirmed)) {
    for (const n of srv.confirmed) {
      if (!state.confirmed.includes(n)) state.confirmed.push(n);
      delete state.pending[n];
    }
    if (srv.debrief) {                   // answered before (perhaps in another browser)
      state.debrief_confirmed = true;
      if (!state.debrief) state.debrief = { stored_on_server: true };
    }
  }
  state.runs += 1;
  saveState();
  return srv;
}

// The rating task's trials (the lab's order, design.js) and screens.
function ratingDesign(done) {
  const { trials, seed } = window.VRC_DESIGN.makeTrials(CFG.pool, participant, CFG.experiment_seed, CFG.practice);
  for (const t of trials) t.stimulus_file = CFG.pool_files[t.file];
  const remaining = trials.filter((t) => !done.has(t.trial));
  const nMain = trials.filter((t) => t.phase === "main").length;
  const nPractice = trials.length - nMain;
  const timeline = [];
  if (done.size === 0) {
    timeline.push(textScreen("instructions", T.instructions, 1.0));
  } else if (remaining.length) {
    timeline.push(textScreen("resume", fmt(T.resume, { next: remaining[0].trial, total: trials.length })));
  }
  remaining.forEach((trial, k) => {
    if (trial.phase === "main" && trial.phase_trial === 1 && nPractice && k > 0) {
      timeline.push(textScreen("practice_done", fmt(T.practice_done, { n: nMain })));
    } else if (trial.phase === "main" && CFG.break_every && k > 0 && trial.phase_trial > 1
               && (trial.phase_trial - 1) % CFG.break_every === 0) {
      timeline.push(textScreen("break", fmt(T.break, { done: trial.phase_trial - 1, total: nMain }), 2.0));
    }
    const next = remaining[k + 1];
    timeline.push(trialBlock(trial, trial.phase === "main" ? nMain : nPractice, next ? next.file : null));
  });
  return { seed, timeline, firstTrial: remaining.length ? remaining[0].trial : null,
           order: trials.map((t) => [t.trial, t.phase, t.sequence_id, t.condition]) };
}

function browserCheck(sessionBody) {
  return {
    type: jsPsychBrowserCheck,
    features: ["width", "height", "browser", "browser_version", "mobile", "os", "vsync_rate"],
    minimum_width: CFG.minimum_width,
    minimum_height: CFG.minimum_height,
    window_resize_message: `<div class="vrc-text">${html(T.online.window_too_small)}</div>`,
    resize_fail_button_text: T.online.resize_fail_button,
    inclusion_function: (d) => !d.mobile && typeof HTMLVideoElement.prototype.requestVideoFrameCallback === "function",
    exclusion_message: () => `<div class="vrc-text">${html(T.online.browser_excluded)}</div>`,
    data: { vrc: "browser_check" },
    on_load: () => announce("browser_check"),
    on_finish: (d) => {
      refreshHz = d.vsync_rate;
      const body = sessionBody();
      body.browser = { name: d.browser, version: d.browser_version, os: d.os, mobile: d.mobile,
                       width: d.width, height: d.height };
      sessionPosted = postUntilDone("session", body).catch((e) => {
        sessionPosted = null;    // refused for good (another set, a lab folder, open elsewhere)
        if (e.reason === "open_elsewhere") announce("open_elsewhere");
        jsPsych.abortExperiment(e.reason === "open_elsewhere"
          ? `<div class="vrc-text">${html(T.online.open_elsewhere_reload)}</div>`
          : `<div class="vrc-text">${html(T.online.refused)}: ${esc(e.message)}</div>`);
      });
      flush();                     // what an earlier page load left unconfirmed
    },
  };
}

function debriefScreens() {
  const out = [textScreen("debrief_intro", T.debrief_intro)];
  const answers = [];
  for (const qid of ["debrief_1", "debrief_2"]) {
    out.push({
      type: jsPsychSurveyText,
      questions: [{ prompt: html(T[qid]), name: qid, rows: 1, columns: 60 }],
      preamble: `<p class="vrc-hint">${html(T.debrief_hint)}</p>`,
      button_label: T.ok_button,
      data: { vrc: qid },
      on_load: () => announce(qid),
      on_finish: (d) => {
        answers.push({ id: qid, question: T[qid], answer: String(d.response[qid] || "").trim(),
                       rt_s: +(d.rt / 1000).toFixed(3) });
        if (qid === "debrief_2") {
          state.debrief = { participant, run: state.runs, lang: CFG.lang, time_utc: utc(),
                            simulated: simulate, answers };
          saveState();
          flush();
        }
      },
    });
  }
  return out;
}

async function main() {
  if (!participant) {
    fatal(T.online.no_participant);
    return;
  }
  if (!new RegExp(CFG.participant_pattern).test(participant)) {
    fatal(fmt(T.online.bad_participant, { id: participant }));
    return;
  }
  const srv = await loadAll();
  const done = new Set([...state.confirmed, ...Object.keys(state.pending).map(Number)]);
  jsPsych = initJsPsych({
    display_element: document.getElementById("vrc-display"),
    on_finish: () => { finished = true; maybeFinish(); },
  });
  // a 2ifc or yesno study: its practice, then the procedure's trials (tasks.js)
  const design = CFG.task ? window.VRC_TASKS.design(APP, done, srv) : ratingDesign(done);
  if (simulate) {
    const model = new window.VRC_SIM.SimulatedModel(CFG.sim, simSeed, CFG.n_teams, CFG.grade_min, CFG.grade_max);
    if (CFG.task) model.observe(params.get("observer") || CFG.task.default_observer, CFG.task.kind);
    new window.VRC_SIM.PageActor(model, speed, CFG.sim.debrief, jsPsych.getDisplayContainerElement()).start();
  }
  const sessionBody = () => ({
    participant, participant_source: pidSource, run: state.runs, experiment_seed: CFG.experiment_seed,
    participant_seed: design.seed.toString(), practice: CFG.practice, site_id: CFG.site_id,
    manifest_sha256: CFG.manifest_sha256, lang: CFG.lang, simulated: simulate, speed,
    simulate_seed: simulate ? simSeed : null, user_agent: navigator.userAgent, screen: screenInfo(),
    window: windowInfo(), refresh_estimate_hz: refreshHz, start_utc: utc(),
    first_trial: design.firstTrial, url_params: Object.fromEntries(params),
    trial_order: design.order,
    prolific: { PROLIFIC_PID: params.get("PROLIFIC_PID"), STUDY_ID: params.get("STUDY_ID"),
                SESSION_ID: params.get("SESSION_ID") },
  });
  const timeline = [browserCheck(sessionBody), {
    type: jsPsychFullscreen,
    fullscreen_mode: true,
    message: `<div class="vrc-text">${html(T.online.fullscreen)}</div>`,
    button_label: T.online.fullscreen_button,
    data: { vrc: "fullscreen" },
    on_load: () => announce("fullscreen"),
  }, ...design.timeline];
  if (!state.debrief) timeline.push(...debriefScreens());
  timeline.push(textScreen("end", T.end, 1.0));
  timeline.push({
    type: jsPsychHtmlKeyboardResponse,
    stimulus: `<div class="vrc-text">${html(T.online.close_page)}</div>`,
    choices: "NO_KEYS",
    trial_duration: 1,
    on_load: () => announce("closing"),
  });
  await jsPsych.run(timeline);
  announce("finished");
  document.getElementById("vrc-display").innerHTML = `<div class="vrc-text">${html(T.online.close_page)}</div>`;
}

// what tasks.js uses of the page
const APP = {
  CFG, T, esc, html, fmt, secs, announce, onKeys, textScreen, readyScreen, clipScreen,
  presentation, store, freeClip, speed, simulate,
  get participant() { return participant; },
  get state() { return state; },
  get jsPsych() { return jsPsych; },
};

window.addEventListener("DOMContentLoaded", () => {
  const start = () => main().catch((e) => fatal(`${T.online.internal_error}: ${e && e.message}`));
  if (CFG.mode === "jatos" && window.jatos) {
    window.jatos.onLoad(() => {
      const q = window.jatos.urlQueryParameters || {};
      if (!participant) {
        pidSource = ID_SOURCES.find((k) => q[k]) || (window.jatos.workerId ? "jatos_worker" : null);
        participant = pidSource === "jatos_worker" ? `jatos${window.jatos.workerId}` : (pidSource ? q[pidSource] : null);
      }
      start();
    });
  } else {
    start();
  }
});
})();
