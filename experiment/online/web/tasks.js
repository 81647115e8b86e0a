// 2ifc and yesno studies in the page (config.js ``task``): the lab's practice, then the trials
// the study's procedure picks one at a time (procedures.js, the port of experiment.procedures).
//
// Each trial: "Get ready ..." (until its clips are in memory), the clip(s) (2ifc: the test and
// the reference clip in the order of the trial's test interval, a blank of blank_ms between),
// the question with two answers (keys 1/2 or C/R, the arrows, or the buttons), optionally the
// confidence 1 ... N; then the post. After a reload the procedure is rebuilt from the answers
// stored (the server's api/state rows and this browser's own), so it goes on exactly as an
// uninterrupted run would.
(function (root) {
"use strict";

// The clips of one trial: {trial, phase, phase_trial, sequence_id, condition, level,
// test_interval, distance, shown (files in order), testView, and the test clip's file facts}.
function trialOf(app, n, phase, k, pick) {
  const { CFG } = app;
  const task = CFG.task, ref = Number(task.study.task.reference);
  const clipAt = (level) => {
    const e = task.clips[pick.condition][pick.sequence_id].find(([lv]) => Math.abs(lv - level) < 1e-9);
    if (!e) throw new Error(`no clip of ${pick.sequence_id} in ${pick.condition} at ${level}`);
    return CFG.pool[e[1]];
  };
  const test = clipAt(pick.level);
  let shown = [test], testView = 0;
  if (task.kind === "2ifc") {
    const other = clipAt(ref);
    shown = pick.test_interval === 1 ? [test, other] : [other, test];
    testView = pick.test_interval === 1 ? 0 : 1;
  }
  return { trial: n, phase, phase_trial: k, sequence_id: pick.sequence_id, condition: pick.condition,
           level: pick.level, test_interval: pick.test_interval, distance: Math.abs(ref - pick.level),
           shown: shown.map((c) => c.file), testView, file: test.file,
           stimulus_file: CFG.pool_files[test.file], sha256: test.sha256, frames: test.frames,
           fps: test.fps };
}

// Two (or N) answer buttons with keys; the value chosen and the device go to ``cur[key]``.
function choiceScreen(app, cur, kind, text, hint, options, info) {
  const { esc, html } = app;
  let off = null;
  return {
    type: jsPsychHtmlButtonResponse,
    stimulus: `<div class="vrc-text">${html(text)}</div>`,
    choices: options.map((o) => o.label),
    button_html: (c, i) => `<button class="jspsych-btn vrc-btn vrc-${kind}" id="vrc-${kind}-${options[i].value}">${esc(c)}</button>`,
    prompt: `<p class="vrc-hint">${html(hint)}</p>`,
    data: { vrc: kind },
    on_load: function () {
      const t = cur.trial;
      app.announce(kind, { trial: { trial: t.trial }, task: app.CFG.task.kind, distance: t.distance,
                           test_interval: t.test_interval, ...info });
      cur[kind] = { device: "mouse" };
      off = app.onKeys((e) => {
        const o = options.find((x) => x.keys.includes(e.key.length === 1 ? e.key.toLowerCase() : e.key));
        const b = o && document.getElementById(`vrc-${kind}-${o.value}`);
        if (b && !b.disabled) { e.preventDefault(); cur[kind].device = "keys"; b.click(); }
      });
    },
    on_finish: function (data) {
      if (off) off();
      cur[kind].value = options[data.response].value;
      cur[kind].rt = data.rt;
    },
  };
}

function answerScreens(app, cur) {
  const { T, CFG } = app;
  const task = CFG.task, t = task.study.task;
  const options = task.kind === "2ifc"
    ? [{ value: "1", label: T.interval_first, keys: ["1", "ArrowLeft"] },
       { value: "2", label: T.interval_second, keys: ["2", "ArrowRight"] }]
    : [{ value: "complete", label: T.answer_complete, keys: ["c", "ArrowLeft"] },
       { value: "reduced", label: T.answer_reduced, keys: ["r", "ArrowRight"] }];
  const out = [choiceScreen(app, cur, "answer", task.question, T[`answer_hint_${task.kind}`], options, {})];
  if (t.confidence) {
    const n = Number(t.confidence_points);
    const labels = { 1: T.confidence_low, [n]: T.confidence_high };
    const conf = [];
    for (let k = 1; k <= n; k++) {
      conf.push({ value: String(k), label: `${k} ${labels[k] || ""}`.trim(), keys: [String(k % 10)] });
    }
    out.push(choiceScreen(app, cur, "confidence", T.confidence, app.fmt(T.confidence_hint, { n }), conf,
                          { points: n }));
  }
  return out;
}

// The screens of one trial; ``get()`` is its trial (known when it starts), ``after(body)``
// runs once its post is stored.
function taskBlock(app, get, nPhase, after) {
  const { T, CFG, html, fmt } = app;
  const cur = { trial: null, viewings: [], start_utc: null, start: 0 };
  const reset = () => Object.assign(cur, { trial: get(), viewings: [], start_utc: null, reviews: 0 });
  const readyHtml = () => `<div class="vrc-text">${html(T.ready)}</div><div class="vrc-progress">${html(
    fmt(T[`progress_${cur.trial.phase}`], { n: cur.trial.phase_trial, total: nPhase }))}</div>`;
  const screens = [app.readyScreen(cur, readyHtml, () => cur.trial.shown, () => null),
                   app.clipScreen(cur, () => cur.trial.shown[0])];
  if (CFG.task.kind === "2ifc") {
    screens.push({
      type: jsPsychHtmlKeyboardResponse,
      stimulus: "",
      choices: "NO_KEYS",
      trial_duration: Math.round(CFG.task.blank_ms / app.speed),
      data: { vrc: "blank" },
      on_load: () => app.announce("blank", { trial: { trial: cur.trial.trial } }),
    }, app.clipScreen(cur, () => cur.trial.shown[1]));
  }
  const answers = answerScreens(app, cur);
  const last = answers[answers.length - 1];
  const finish = last.on_finish;
  last.on_finish = function (data) {
    finish.call(this, data);
    const t = cur.trial, a = cur.answer, c = cur.confidence;
    const response = CFG.task.kind === "2ifc" ? Number(a.value !== String(t.test_interval))
      : Number(a.value === "reduced");
    const body = {
      ...app.presentation(t, cur, t.testView), intensity: t.level, test_interval: t.test_interval,
      answer: a.value, rt_answer_s: app.secs(a.rt), device_answer: a.device,
      confidence: c ? Number(c.value) : null, rt_confidence_s: c ? app.secs(c.rt) : null, response,
    };
    after(body);                     // kept with the answers, then stored (one saveState)
    app.store(body);
    for (const f of t.shown) app.freeClip(f);
  };
  return { timeline: [...screens, ...answers], reset, current: () => cur.trial };
}

// The participant's procedure after the answers stored: the server's rows (api/state) and this
// browser's own (kept with every answer, also on JATOS), replayed in trial order; ``keep``
// adds an answer.
function restore(app, srv) {
  const { CFG } = app;
  const task = CFG.task, P = root.VRC_PROCEDURES;
  const st = app.state;
  st.task_rows = st.task_rows || {};            // every answered trial, kept for a reload
  const keep = (body) => {
    st.task_rows[body.trial] = { trial: body.trial, phase: body.phase, sequence_id: body.sequence_id,
                                 condition: body.condition, level: body.intensity,
                                 test_interval: body.test_interval, response: body.response };
  };
  for (const r of (srv && srv.rows) || []) st.task_rows[r.trial] = r;
  for (const b of Object.values(st.pending)) {     // answered, not yet confirmed
    if (!st.task_rows[b.trial] && b.intensity !== undefined) keep(b);
  }
  const proc = P.rebuild(task.study, task.sequences, CFG.experiment_seed, app.participant,
                         Object.values(st.task_rows).filter((r) => r.phase === "main")
                           .sort((a, b) => a.trial - b.trial));
  return { proc, keep };
}

// The design of this participant: its practice and procedure, their screens, the order the
// session post carries and the trial to go on with.
function design(app, done, srv) {
  const { CFG, T, fmt } = app;
  const task = CFG.task, P = root.VRC_PROCEDURES;
  const seed = root.VRC_DESIGN.participantSeed(CFG.experiment_seed, app.participant);
  const picks = P.practicePicks(task.study, task.groups, task.sequences, seed, CFG.practice);
  const practice = picks.map((p, i) => trialOf(app, i + 1, "practice", i + 1, p));
  const nP = practice.length, nMain = task.n_main;
  const { proc, keep } = restore(app, srv);
  let ran = 0;                                  // trials shown in this page load
  const left = practice.filter((t) => !done.has(t.trial));
  const next = proc.nextTrial();
  const firstTrial = left.length ? left[0].trial : (next ? nP + next.n : null);
  const timeline = [];
  if (done.size === 0) timeline.push(app.textScreen("instructions", task.instructions, 1.0));
  else if (firstTrial) timeline.push(app.textScreen("resume", fmt(T.resume, { next: firstTrial, total: nP + nMain })));
  for (const t of left) {
    const b = taskBlock(app, () => t, nP, (body) => { keep(body); ran += 1; });
    b.reset();
    timeline.push({ timeline: b.timeline });
  }
  const main = taskBlock(app, () => {
    const p = proc.nextTrial();
    return trialOf(app, nP + p.n, "main", p.n, p);
  }, nMain, (body) => { keep(body); proc.addResponse(body.response); ran += 1; });
  const mainTrial = () => main.current();
  const begin = () => { if (proc.nextTrial() === null) return false; main.reset(); return true; };
  timeline.push({
    timeline: [{
      timeline: [
        { timeline: [app.textScreen("practice_done", fmt(T.practice_done, { n: nMain }))],
          conditional_function: () => mainTrial().phase_trial === 1 && nP > 0 && ran > 0 },
        { timeline: [app.textScreen("break", () => fmt(T.break, { done: mainTrial().phase_trial - 1, total: nMain }), 2.0)],
          conditional_function: () => {
            const k = mainTrial().phase_trial;
            return !(k === 1 && nP > 0) && CFG.break_every > 0 && ran > 0 && k > 1 && (k - 1) % CFG.break_every === 0;
          } },
        ...main.timeline],
    }],
    conditional_function: begin,
    loop_function: begin,
  });
  return { seed, timeline, firstTrial,
           order: practice.map((t) => [t.trial, t.phase, t.sequence_id, t.condition, t.level, t.test_interval]) };
}

const API = { design, trialOf };
root.VRC_TASKS = API;
if (typeof module !== "undefined" && module.exports) module.exports = API;
})(typeof window !== "undefined" ? window : globalThis);
