// The simulated participant of the page (?simulate=1[&speed=10][&sim_seed=1]): the lab's
// experiment/responders.py SimulatedParticipant, ported number for number (same numpy streams,
// see numpy_random.js), acting through the real page: it presses keys and clicks the buttons,
// the slider and the form that a person would use.
//
//   grade(team) = grade_mean + observer offset + skill_slope * (skill - mean skill)
//                 + condition_effect[condition] + N(0, trial_sd), mapped onto the study's
//                 grade scale, rounded, clipped to it
//   skill = n_teams + 1 - rank; choice = the team with the higher grade (a tie: either, at random)
(function (root) {
"use strict";
const NP = root.VRC_NP || require("./numpy_random.js");

class SimulatedModel {
  // m: the SIM_* settings of experiment/defaults.py (written into the site's config)
  constructor(m, seed, nTeams, gradeMin, gradeMax) {
    this.m = m;
    this.seed = Number(seed);
    this.nTeams = Number(nTeams);
    this.gradeMin = gradeMin;
    this.gradeMax = gradeMax;
    this.offset = NP.defaultRng([this.seed, 0]).normal(0, m.observer_sd);
    this.rtRng = NP.defaultRng([this.seed, 1]);
  }
  // The answers to one trial, deterministic in (seed, trial number) as in the lab.
  answers(trial) {
    const m = this.m;
    const rng = NP.defaultRng([this.seed, 2, Number(trial.trial)]);
    const centre = (this.nTeams + 1) / 2;
    const grade = (rank) => {
      const skill = this.nTeams + 1 - rank;
      const eff = Object.prototype.hasOwnProperty.call(m.condition_effect, trial.condition)
        ? m.condition_effect[trial.condition] : 0.0;
      let g = m.grade_mean + this.offset + m.skill_slope * (skill - centre) + eff
        + rng.normal(0, m.trial_sd);
      // the model's 0..12 grade mapped linearly onto the study's scale (as in the lab)
      const span = m.scale_max - m.scale_min;
      g = this.gradeMin + (g - m.scale_min) * (this.gradeMax - this.gradeMin) / span;
      return Math.min(Math.max(NP.rint(g), this.gradeMin), this.gradeMax);
    };
    const ga = grade(trial.rank_a), gb = grade(trial.rank_b);
    const choice = ga > gb ? "A" : gb > ga ? "B" : (rng.random() < 0.5 ? "A" : "B");
    let reviews = 0;
    while (reviews < m.max_reviews && rng.random() < m.review_p) reviews += 1;
    const dev = () => (rng.random() < m.mouse_p ? "mouse" : "keys");
    const choiceDevice = dev();
    const gradeDevices = [dev(), dev()];
    return { grade_a: ga, grade_b: gb, choice, reviews, choice_device: choiceDevice,
             grade_devices: gradeDevices };
  }
  // A 2ifc or yesno study: the observer of experiment/procedures/observer.py (?observer=).
  observe(spec, task) {
    this.observer = parseObserver(spec, task);
  }
  // (answer as on screen, device, confidence) of a task trial, deterministic in (seed, trial
  // number) as the lab's SimulatedParticipant.task_answer
  taskAnswer(trialNumber, task, distance, testInterval, points) {
    const rng = NP.defaultRng([this.seed, 3, Number(trialNumber)]);
    const yes = rng.random() < this.observer.p(distance);
    let answer;
    if (task === "2ifc") answer = yes ? String(3 - Number(testInterval)) : String(Number(testInterval));
    else answer = yes ? "reduced" : "complete";
    const device = rng.random() < this.m.mouse_p ? "mouse" : "keys";
    const confidence = points ? rng.bounded(points - 1) + 1 : null;
    return { answer, device, confidence };
  }
  rt(speed) {
    return this.m.rt_median_s * Math.exp(this.rtRng.normal(0, this.m.rt_log_sd)) / speed;
  }
}

// The psychometric function of the lab's simulated observer (experiment/procedures/observer.py):
// p(d) = guess + (1 - guess - lapse) (1 - exp(-ln 2 (d / threshold)^slope)) of the distance d.
class Weibull {
  constructor(threshold, slope, lapse, guess) {
    Object.assign(this, { threshold, slope, lapse, guess });
  }
  p(distance) {
    const d = Math.max(Number(distance), 0);
    const f = 1 - Math.exp(-Math.log(2) * (d / this.threshold) ** this.slope);
    return this.guess + (1 - this.guess - this.lapse) * f;
  }
}

// "weibull:threshold=0.35,slope=3,lapse=0.02[,guess=G]" (observer.parse_observer; guess 0.5 in
// 2ifc, 0 in yesno); an Error naming what was expected otherwise
function parseObserver(spec, task) {
  const expected = 'expected "weibull:threshold=T,slope=B,lapse=L" (T > 0, B > 0, 0 <= L < 0.5)';
  const text = String(spec);
  const i = text.indexOf(":");
  const name = i < 0 ? text : text.slice(0, i), rest = i < 0 ? "" : text.slice(i + 1);
  if (name.trim() !== "weibull" || !rest) throw new Error(`observer ${JSON.stringify(text)}: ${expected}`);
  const v = { guess: task === "2ifc" ? 0.5 : 0.0, lapse: 0.0 };
  for (const part of rest.split(",")) {
    const j = part.indexOf("=");
    const k = (j < 0 ? part : part.slice(0, j)).trim(), x = j < 0 ? NaN : Number(part.slice(j + 1).trim());
    if (j < 0 || !["threshold", "slope", "lapse", "guess"].includes(k) || part.slice(j + 1).trim() === "" || Number.isNaN(x)) {
      throw new Error(`observer ${JSON.stringify(text)}: ${JSON.stringify(part.trim())} is not a setting; ${expected}`);
    }
    v[k] = x;
  }
  if (!(v.threshold > 0) || !(v.slope > 0) || !(v.lapse >= 0 && v.lapse < 0.5) || !(v.guess >= 0 && v.guess < 1 - v.lapse)) {
    throw new Error(`observer ${JSON.stringify(text)}: ${expected}`);
  }
  return new Weibull(v.threshold, v.slope, v.lapse, v.guess);
}

// Acts on the page: looks at the screen the app announces (window.VRC_SCREEN) and, when its
// response time has passed, does one action per tick.
class PageActor {
  constructor(model, speed, debrief, container) {
    this.model = model;
    this.speed = speed;
    this.debrief = debrief;
    this.container = container;
    this.screenId = null;
    this.queue = [];
    this.due = 0;
    this.idleSince = null;
    this.timer = null;
  }
  start() {
    this.timer = setInterval(() => this.tick(), 10);
  }
  stop() {
    clearInterval(this.timer);
  }
  tick() {
    const scr = root.VRC_SCREEN;
    const now = performance.now() / 1000;
    if (!scr) return;
    if (scr.id !== this.screenId) {
      this.screenId = scr.id;
      this.queue = this.plan(scr);
      this.due = now + (scr.kind === "clip" ? 0 : this.model.rt(this.speed));
      this.idleSince = null;
    }
    if (!this.queue.length) {
      // The screen ignored the answer (e.g. given before it accepted one): answer again.
      if (this.idleSince === null) this.idleSince = now;
      else if (now - this.idleSince > 1.0 / this.speed + 0.25) {
        this.queue = this.plan(scr);
        this.idleSince = null;
      }
      return;
    }
    if (now < this.due) return;
    const [action, arg, pause] = this.queue.shift();
    this[action](arg);
    this.due = now + pause;
  }
  key(key) {
    const opts = { key, bubbles: true, cancelable: true };
    const target = document.activeElement && document.activeElement !== document.body
      ? document.activeElement : this.container;
    target.dispatchEvent(new KeyboardEvent("keydown", opts));
    target.dispatchEvent(new KeyboardEvent("keyup", opts));
  }
  click(selector) {
    const el = document.querySelector(selector);
    if (!el) return;
    const r = el.getBoundingClientRect();
    const at = { bubbles: true, cancelable: true, clientX: r.left + r.width / 2,
                 clientY: r.top + r.height / 2, button: 0 };
    el.dispatchEvent(new MouseEvent("mousedown", at));
    el.dispatchEvent(new MouseEvent("mouseup", at));
    el.click();
  }
  slider(value) {
    // a click on the scale at `value`: the range input moves there (as the browser does it)
    const el = document.querySelector("#jspsych-html-slider-response-response");
    if (!el) return;
    el.dispatchEvent(new MouseEvent("mousedown", { bubbles: true }));
    el.value = String(value);
    el.dispatchEvent(new Event("input", { bubbles: true }));
    el.dispatchEvent(new MouseEvent("mouseup", { bubbles: true }));
    el.dispatchEvent(new Event("change", { bubbles: true }));
  }
  type(text) {
    const el = document.querySelector("#input-0");
    if (!el) return;
    el.value += text;
    el.dispatchEvent(new Event("input", { bubbles: true }));
  }
  plan(scr) {
    const short = 0.05 / this.speed;
    const kind = scr.kind, info = scr.info || {};
    const trial = info.trial;
    if (["instructions", "break", "practice_done", "resume", "debrief_intro", "end"].includes(kind)) {
      return [["key", " ", short]];
    }
    if (kind === "fullscreen") return [["click", "#jspsych-fullscreen-btn", short]];
    if (kind === "review") {
      const a = this.model.answers(trial);
      const again = info.reviews < a.reviews;
      if (a.choice_device === "keys") return [["key", again ? "r" : " ", short]];
      return [["click", `#vrc-btn-${again ? "again" : "continue"}`, short]];
    }
    if (kind === "choice") {
      const a = this.model.answers(trial);
      if (a.choice_device === "keys") return [["key", a.choice.toLowerCase(), short]];
      return [["click", `#vrc-team-${a.choice}`, short]];
    }
    if (kind === "grade_a" || kind === "grade_b") {
      const a = this.model.answers(trial);
      const team = kind === "grade_a" ? 0 : 1;
      const value = team === 0 ? a.grade_a : a.grade_b;
      if (a.grade_devices[team] === "mouse") {
        return [["slider", value, short], ["click", "#jspsych-html-slider-response-next", short]];
      }
      const mid = Math.floor((this.model.gradeMin + this.model.gradeMax) / 2);
      const acts = [["key", "ArrowRight", short]];          // the first arrow puts it mid-scale
      const step = value > mid ? "ArrowRight" : "ArrowLeft";
      for (let i = 0; i < Math.abs(value - mid); i++) acts.push(["key", step, short]);
      acts.push(["key", "Enter", short]);
      return acts;
    }
    if (kind === "answer" || kind === "confidence") {
      const a = this.model.taskAnswer(trial.trial, info.task, info.distance, info.test_interval, info.points || 0);
      const value = kind === "answer" ? a.answer : String(a.confidence);
      if (a.device === "keys") {
        const keys = { 1: "1", 2: "2", complete: "c", reduced: "r" };
        return [["key", kind === "answer" ? keys[value] : String(Number(value) % 10), short]];
      }
      return [["click", `#vrc-${kind}-${value}`, short]];
    }
    if (kind === "debrief_1" || kind === "debrief_2") {
      const answer = this.debrief[kind === "debrief_1" ? 0 : 1];
      const acts = [];
      for (let i = 0; i < answer.length; i += 8) acts.push(["type", answer.slice(i, i + 8), short]);
      acts.push(["click", "#jspsych-survey-text-next", short]);
      return acts;
    }
    return [];
  }
}

const API = { SimulatedModel, PageActor, Weibull, parseObserver };
root.VRC_SIM = API;
if (typeof module !== "undefined" && module.exports) module.exports = API;
})(typeof window !== "undefined" ? window : globalThis);
