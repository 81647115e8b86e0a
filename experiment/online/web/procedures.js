// The procedures of 2ifc and yesno studies in the browser: experiment/procedures (Python) ported
// choice for choice, so that the page shows the trials the lab would show for the same
// participant and answers (tests/test_online_procedures.py runs this file in Node against
// Python on recorded histories and on fresh random ones).
//
//   constant    every level x repeats x sequences x conditions, permutation(N), then for 2ifc
//               one random() < 0.5 per trial (experiment/procedures/constant.py)
//   staircase   PsychoPy's StairHandler (n-up/n-down, step sizes, reversals, bounds) on the
//               ladder of levels, interleaved as MultiStairHandler(method="random") does it
//   quest_plus  questplus' QUEST+ (linear Weibull, minimum expected entropy) per condition
//
// Every random number comes from numpy's default_rng(participant seed) (numpy_random.js),
// drawn in the Python order: the pass order (a shuffle when a pass starts), the sequence
// (each stair's own permutation of the sequences), the 2ifc interval.
(function (root) {
"use strict";
const NP = root.VRC_NP || require("./numpy_random.js");
const D = root.VRC_DESIGN || require("./design.js");

const near = (a, b) => Math.abs(a - b) < 1e-9;
function argmin(values) {
  // numpy.argmin: the first of equal minima
  let best = 0;
  for (let i = 1; i < values.length; i++) if (values[i] < values[best]) best = i;
  return best;
}

// --- the shared part (experiment/procedures/base.py) --------------------------------------
class Procedure {
  constructor(study, sequences, rng) {
    if (!sequences.length) throw new Error("the stimulus set has no sequences");
    this.task = study.task;
    this.proc = study.procedure;
    this.sequences = sequences.slice();
    this.conditions = study.conditions.map((c) => c.name);
    this.reference = Number(this.task.reference);
    this.levels = this.proc.levels.map(Number);
    this.rng = rng;
    this.pending = null;
    this.done = 0;
  }
  nextTrial() {
    if (this.pending === null) this.pending = this._next();
    return this.pending;
  }
  addResponse(response) {
    if (this.pending === null) throw new Error("addResponse without a pending trial");
    if (response !== 0 && response !== 1) throw new Error(`response ${response}: expected 1 or 0`);
    this._add(response);
    this.pending = null;
    this.done += 1;
  }
  distance(level) {
    return Math.abs(this.reference - level);
  }
  drawInterval() {
    if (this.task.kind !== "2ifc") return null;
    return this.rng.random() < 0.5 ? 1 : 2;
  }
  pick(n, condition, sequence, level, stair) {
    return { n, condition, sequence_id: sequence, level, distance: this.distance(level),
             stair_id: stair, test_interval: this.drawInterval() };
  }
}

class ConstantStimuli extends Procedure {
  constructor(...args) {
    super(...args);
    this.kind = "constant";
    const rep = Number(this.proc.repeats || 1);
    const plan = [];
    for (const c of this.conditions) {
      for (const q of this.sequences) {
        for (const x of this.levels) for (let r = 0; r < rep; r++) plan.push([c, q, x]);
      }
    }
    const order = this.rng.permutation(plan.length);
    this.plan = order.map((i, k) => this.pick(k + 1, ...plan[i], plan[i][0]));
  }
  get planned() { return [this.plan.length, this.plan.length]; }
  _next() { return this.done < this.plan.length ? this.plan[this.done] : null; }
  _add() { /* the order does not depend on the answers */ }
}

// --- PsychoPy's StairHandler (psychopy/data/staircase.py), stepType "lin" -----------------
class StairHandler {
  constructor(o) {
    this.label = o.label;
    this.nUp = o.nUp; this.nDown = o.nDown;
    this.applyInitialRule = o.applyInitialRule;
    this.stepSizes = o.stepSizes.slice();
    this.variableStep = this.stepSizes.length > 1;
    this.stepSizeCurrent = this.stepSizes[0];
    this.nReversals = Math.max(o.nReversals, this.stepSizes.length);
    this.nTrials = o.nTrials;
    this.minVal = o.minVal; this.maxVal = o.maxVal;
    this.finished = false;
    this.data = []; this.intensities = []; this.reversalIntensities = [];
    this.currentDirection = "start";
    this.correctCounter = 0;
    this.nextIntensity = o.startVal;
    this.initialRule = false;
  }
  next() {
    if (this.finished) return null;             // PsychoPy raises StopIteration
    this.intensities.push(this.nextIntensity);
    return this.nextIntensity;
  }
  addResponse(result) {
    const prev = this.data.length ? this.data[this.data.length - 1] : null;
    this.data.push(result);
    if (result === 1) this.correctCounter = prev === 1 ? this.correctCounter + 1 : 1;
    else this.correctCounter = prev === 0 ? this.correctCounter - 1 : -1;
    this.calculateNextIntensity();
  }
  calculateNextIntensity() {
    const last = this.data[this.data.length - 1];
    let reversal = false;
    if (!this.reversalIntensities.length && this.applyInitialRule) {
      if (last === 1) { reversal = this.currentDirection === "up"; this.currentDirection = "down"; }
      else { reversal = this.currentDirection === "down"; this.currentDirection = "up"; }
    } else if (this.correctCounter >= this.nDown) {
      reversal = !["start", "down"].includes(this.currentDirection);
      this.currentDirection = "down";
    } else if (this.correctCounter <= -this.nUp) {
      reversal = !["start", "up"].includes(this.currentDirection);
      this.currentDirection = "up";
    }
    if (reversal) {
      if (!this.reversalIntensities.length && this.applyInitialRule) this.initialRule = true;
      this.reversalIntensities.push(this.intensities[this.intensities.length - 1]);
    }
    if (this.reversalIntensities.length >= this.nReversals && this.intensities.length >= this.nTrials) {
      this.finished = true;
    }
    if (reversal && this.variableStep) {
      const n = this.reversalIntensities.length;
      this.stepSizeCurrent = n >= this.stepSizes.length ? this.stepSizes[this.stepSizes.length - 1]
        : this.stepSizes[n];
    }
    if ((!this.reversalIntensities.length || this.initialRule) && this.applyInitialRule) {
      this.initialRule = false;
      if (last === 1) this.step(-1); else this.step(1);
    } else if (this.correctCounter >= this.nDown) {
      this.step(-1);
    } else if (this.correctCounter <= -this.nUp) {
      this.step(1);
    }
  }
  step(sign) {
    this.nextIntensity += sign * this.stepSizeCurrent;
    if (this.minVal !== null && this.nextIntensity < this.minVal) this.nextIntensity = this.minVal;
    if (this.maxVal !== null && this.nextIntensity > this.maxVal) this.nextIntensity = this.maxVal;
    this.correctCounter = 0;
  }
}

// --- questplus' QuestPlusWeibull (linear scale, min_entropy) via PsychoPy's handler --------
class QuestPlusHandler {
  constructor(o) {
    this.label = o.label;
    this.nTrials = o.nTrials;
    this.x = o.intensityVals.slice();
    this.startVal = o.startIntensity;
    this.finished = false;
    this.data = []; this.intensities = [];
    const T = o.thresholdVals, S = o.slopeVals, G = o.lowerAsymptoteVals, L = o.lapseRateVals;
    const wt = o.prior && o.prior.threshold ? o.prior.threshold : T.map(() => 1);
    const ws = o.prior && o.prior.slope ? o.prior.slope : S.map(() => 1);
    const wl = o.prior && o.prior.lapseRate ? o.prior.lapseRate : L.map(() => 1);
    // the posterior over (threshold, slope, lower asymptote, lapse), flattened in that order
    const n = T.length * S.length * G.length * L.length;
    this.post = new Float64Array(n);
    this.lik = [new Float64Array(n * this.x.length), new Float64Array(n * this.x.length)];
    let k = 0, total = 0;
    for (let a = 0; a < T.length; a++) for (let b = 0; b < S.length; b++) {
      for (let c = 0; c < G.length; c++) for (let d = 0; d < L.length; d++, k++) {
        this.post[k] = wt[a] * ws[b] * 1 * wl[d];
        total += this.post[k];
        for (let i = 0; i < this.x.length; i++) {
          const p = 1 - L[d] - (1 - G[c] - L[d]) * Math.exp(-((this.x[i] / T[a]) ** S[b]));
          this.lik[0][i * n + k] = p;               // response 1 (responseVals [1, 0])
          this.lik[1][i * n + k] = 1 - p;
        }
      }
    }
    for (let j = 0; j < n; j++) this.post[j] /= total;
    this.n = n;
    this.nextIntensity = this.startVal !== null ? this.startVal : this.nextStim();
  }
  nextStim() {
    // argmin over intensities of the expected entropy of the posterior after the answer
    const n = this.n, eh = [];
    for (let i = 0; i < this.x.length; i++) {
      let e = 0;
      for (let r = 0; r < 2; r++) {
        const lik = this.lik[r];
        let pk = 0;
        for (let j = 0; j < n; j++) pk += this.post[j] * lik[i * n + j];
        let h = 0;
        for (let j = 0; j < n; j++) {
          const v = this.post[j] * lik[i * n + j] / pk;
          if (v > 0) h -= v * Math.log(v);
        }
        e += pk * h;
      }
      eh.push(e);
    }
    return this.x[argmin(eh)];
  }
  next() {
    this.finished = this.intensities.length >= this.nTrials;
    if (this.finished) return null;
    const first = this.intensities.length === 0 && this.startVal !== null;
    this.intensities.push(first ? this.startVal : this.nextStim());
    this.nextIntensity = this.intensities[this.intensities.length - 1];
    return this.nextIntensity;
  }
  addResponse(response) {
    this.data.push(response);
    const x = this.intensities[this.intensities.length - 1];
    const i = this.x.findIndex((v) => v === x);
    const lik = this.lik[response === 1 ? 0 : 1], n = this.n;
    let total = 0;
    for (let j = 0; j < n; j++) { this.post[j] *= lik[i * n + j]; total += this.post[j]; }
    for (let j = 0; j < n; j++) this.post[j] /= total;
  }
}

// --- interleaving (experiment/procedures/interleave.py: MultiStairHandler "random") -------
class Adaptive extends Procedure {
  constructor(...args) {
    super(...args);
    this.stairs = this.makeStairs();          // [[stair id, condition, handler]]
    this.conditionOf = Object.fromEntries(this.stairs.map(([s, c]) => [s, c]));
    this.queue = Object.fromEntries(this.stairs.map(([s]) => [s, []]));
    this.running = this.stairs.map((s) => s[2]);
    this.passRemaining = this.shuffled(this.running);      // MultiStairHandler.__init__
    this.current = null;
  }
  shuffled(list) {
    // Generator.shuffle of a list draws as permutation: random_interval(i), i = n-1 ... 1
    const out = list.slice();
    for (let i = out.length - 1; i >= 1; i--) {
      const j = this.rng.interval(i);
      const t = out[j]; out[j] = out[i]; out[i] = t;
    }
    return out;
  }
  _next() {
    if (!this.passRemaining.length) {
      if (!this.running.length) return null;
      this.passRemaining = this.shuffled(this.running);
    }
    this.current = this.passRemaining.shift();
    const value = this.current.next();
    if (value === null) return null;           // PsychoPy: StopIteration ends the handler
    const sid = this.current.label;
    if (!this.queue[sid].length) this.queue[sid] = this.rng.permutation(this.sequences.length);
    const seq = this.sequences[this.queue[sid].shift()];
    return this.pick(this.done + 1, this.conditionOf[sid], seq, this.levelOf(value), sid);
  }
  _add(response) {
    const stair = this.current;
    stair.addResponse(response);
    const out = () => { this.running = this.running.filter((s) => s !== stair); };
    if (stair.finished) out();                 // MultiStairHandler.addResponse
    this.afterResponse(stair);
    if (this.running.includes(stair) && stair.data.length >= this.cap) {
      stair.finished = true;
      out();
    }
  }
  afterResponse() { /* per procedure */ }
  get planned() { return [this.stairs.length * this.minTrials, this.stairs.length * this.cap]; }
}

class Staircase extends Adaptive {
  makeStairs() {
    this.kind = "staircase";
    const p = this.proc;
    const [lo, hi] = p.bounds;
    const inside = this.levels.filter((x) => lo - 1e-9 <= x && x <= hi + 1e-9);
    if (!inside.length) throw new Error(`[procedure] bounds ${p.bounds}: no level inside`);
    // sorted by distance (Python's sort is stable, as Array.prototype.sort is)
    this.ladder = inside.slice().sort((a, b) => this.distance(a) - this.distance(b));
    this.ladderD = this.ladder.map((x) => this.distance(x));
    this.byIndex = (p.step_unit || "index") === "index";
    const n = Number(p.stairs || 1), last = this.ladder.length - 1;
    const per = (total) => Math.ceil(total / n);
    this.minTrials = per(Number(p.trials));
    this.cap = per(Number(p.max_trials));
    const starts = p.start && p.start.length ? p.start.map((x) => this.rung(x))
      : Array.from({ length: n }, (_, k) => (n > 1 ? last - NP.rint(k * last / (n - 1)) : last));
    const out = [];
    for (const c of this.conditions) {
      for (let k = 0; k < n; k++) {
        const sid = n === 1 ? c : `${c}/${k + 1}`;
        out.push([sid, c, new StairHandler({
          label: sid, startVal: this.byIndex ? starts[k] : this.ladderD[starts[k]],
          nTrials: this.minTrials, nReversals: Number(p.reversals), stepSizes: p.step_sizes.map(Number),
          nUp: Number(p.n_up), nDown: Number(p.n_down),
          minVal: this.byIndex ? 0 : this.ladderD[0], maxVal: this.byIndex ? last : this.ladderD[last],
          applyInitialRule: !!p.apply_initial_rule })]);
      }
    }
    return out;
  }
  rung(level) {
    const i = this.ladder.findIndex((x) => near(x, Number(level)));
    if (i < 0) throw new Error(`[procedure] start = ${level}: not a level within the bounds`);
    return i;
  }
  rungOf(value) {
    if (this.byIndex) return Math.min(Math.max(NP.rint(value), 0), this.ladder.length - 1);
    return argmin(this.ladderD.map((d) => Math.abs(d - value)));
  }
  levelOf(value) { return this.ladder[this.rungOf(value)]; }
  afterResponse(stair) {
    if (!this.byIndex) stair.nextIntensity = this.ladderD[this.rungOf(stair.nextIntensity)];
  }
}

class QuestPlus extends Adaptive {
  makeStairs() {
    this.kind = "quest_plus";
    const p = this.proc;
    this.minTrials = this.cap = Number(p.trials);
    const d = [...new Set(this.levels.map((x) => this.distance(x)))].sort((a, b) => a - b);
    this.intensities = d;
    this.levelAt = new Map(this.levels.map((x) => [this.distance(x), x]));
    const prior = {};
    for (const [k, w] of [["threshold", "threshold_prior"], ["slope", "slope_prior"], ["lapseRate", "lapse_prior"]]) {
      if (p[w] !== null && p[w] !== undefined) prior[k] = p[w].map(Number);
    }
    const start = p.start === null || p.start === undefined ? null : this.distance(Number(p.start));
    return this.conditions.map((c) => [c, c, new QuestPlusHandler({
      label: c, nTrials: this.minTrials, intensityVals: d, thresholdVals: p.thresholds.map(Number),
      slopeVals: p.slopes.map(Number), lowerAsymptoteVals: p.guess.map(Number),
      lapseRateVals: p.lapses.map(Number), prior, startIntensity: start })]);
  }
  levelOf(value) {
    const i = argmin(this.intensities.map((x) => Math.abs(x - value)));
    return this.levelAt.get(this.intensities[i]);
  }
}

const KINDS = { constant: ConstantStimuli, staircase: Staircase, quest_plus: QuestPlus };

// The study's procedure for one participant (experiment.procedures.make_procedure); ``study``
// holds ``task``, ``procedure`` (resolved, as the build writes them) and ``conditions``.
function makeProcedure(study, sequences, experimentSeed, participant) {
  const seed = D.participantSeed(experimentSeed, participant);
  return new KINDS[study.procedure.kind](study, sequences, NP.defaultRng(seed));
}

// The practice trials of a 2ifc or yesno study (experiment.procedures.practice_picks): each at
// the easiest level, condition and sequence at random from default_rng([participant seed, 1]).
function practicePicks(study, groups, sequences, pseed, n) {
  const rng = NP.defaultRng([BigInt(pseed), 1]);
  const ref = Number(study.task.reference);
  let level = study.procedure.levels[0];
  for (const x of study.procedure.levels) if (Math.abs(ref - x) > Math.abs(ref - level)) level = x;
  const out = [];
  for (let k = 1; k <= n; k++) {
    const g = groups[rng.bounded(groups.length - 1)];
    const seq = sequences[rng.bounded(sequences.length - 1)];
    const interval = study.task.kind === "2ifc" ? (rng.random() < 0.5 ? 1 : 2) : null;
    out.push({ n: k, condition: g, sequence_id: seq, level: Number(level), test_interval: interval });
  }
  return out;
}

// Replays answers (``rows``: [{sequence_id, condition, level, test_interval, response}] of the
// procedure's trials in order) as experiment.procedures.rebuild does; throws where a row is not
// what the procedure picks (another study, seed or participant).
function rebuild(study, sequences, experimentSeed, participant, rows) {
  const proc = makeProcedure(study, sequences, experimentSeed, participant);
  rows.forEach((row, k) => {
    const pick = proc.nextTrial();
    const same = pick && pick.sequence_id === row.sequence_id && pick.condition === row.condition
      && near(pick.level, Number(row.level)) && String(pick.test_interval) === String(row.test_interval);
    if (!same) throw new Error(`main trial ${k + 1}: not the trial the procedure picks`);
    proc.addResponse(Number(row.response));
  });
  return proc;
}

const API = { makeProcedure, practicePicks, rebuild, StairHandler, QuestPlusHandler };
root.VRC_PROCEDURES = API;
if (typeof module !== "undefined" && module.exports) module.exports = API;
})(typeof window !== "undefined" ? window : globalThis);
