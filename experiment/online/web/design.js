// The trial order of a participant, exactly as experiment/design.py makes it for the lab:
// participant seed = sha256("<experiment seed>:<participant>")[:8] big-endian; numpy
// default_rng(seed) draws the practice trials (choice without replacement) and then a
// permutation of all clips. The pool comes from the site's config, sorted by
// (sequence_id, condition) as the lab sorts it.
(function (root) {
"use strict";
const NP = root.VRC_NP || require("./numpy_random.js");

function participantSeed(experimentSeed, participant) {
  const digest = NP.sha256(NP.utf8(`${BigInt(experimentSeed)}:${participant}`));
  let v = 0n;
  for (let i = 0; i < 8; i++) v = (v << 8n) | BigInt(digest[i]);
  return v;
}

function makeTrials(pool, participant, experimentSeed, practice) {
  const seed = participantSeed(experimentSeed, participant);
  const rng = NP.defaultRng(seed);
  const prac = practice ? rng.choiceNoReplace(pool.length, practice).map((i) => pool[i]) : [];
  const main = rng.permutation(pool.length).map((i) => pool[i]);
  const trials = [];
  for (const [phase, clips] of [["practice", prac], ["main", main]]) {
    clips.forEach((c, k) => {
      trials.push({ trial: trials.length + 1, phase, phase_trial: k + 1,
                    sequence_id: c.sequence_id, condition: c.condition, file: c.file,
                    sha256: c.sha256, frames: c.frames, fps: c.fps, team_a: c.team_a,
                    team_b: c.team_b, rank_a: c.rank_a, rank_b: c.rank_b });
    });
  }
  return { trials, seed };
}

const API = { participantSeed, makeTrials };
root.VRC_DESIGN = API;
if (typeof module !== "undefined" && module.exports) module.exports = API;
})(typeof window !== "undefined" ? window : globalThis);
