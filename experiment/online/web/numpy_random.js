// The parts of numpy's random module that the lab session uses, bit for bit: SeedSequence,
// PCG64 (numpy.random.default_rng), Generator.choice(n, k, replace=False),
// Generator.permutation(n), Generator.random() and Generator.normal() (ziggurat), plus SHA-256.
// A port of numpy 2.x (numpy/random/bit_generator.pyx, _generator.pyx, src/pcg64,
// src/distributions; BSD-3-Clause): the same seed gives the same numbers as in Python, which
// tests/test_online_order.py checks against numpy itself.
(function (root) {
"use strict";

// --- SHA-256 (synchronous; crypto.subtle exists only on https and localhost) ----------------
const K256 = new Uint32Array([
  0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
  0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
  0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
  0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
  0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
  0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
  0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
  0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2]);

function sha256(bytes) {
  const n = bytes.length;
  const padded = new Uint8Array(((n + 9 + 63) >> 6) << 6);
  padded.set(bytes);
  padded[n] = 0x80;
  const bits = n * 8;
  const view = new DataView(padded.buffer);
  view.setUint32(padded.length - 8, Math.floor(bits / 0x100000000));
  view.setUint32(padded.length - 4, bits >>> 0);
  const h = new Uint32Array([0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                             0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19]);
  const w = new Uint32Array(64);
  const rotr = (x, r) => (x >>> r) | (x << (32 - r));
  for (let off = 0; off < padded.length; off += 64) {
    for (let i = 0; i < 16; i++) w[i] = view.getUint32(off + 4 * i);
    for (let i = 16; i < 64; i++) {
      const s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >>> 3);
      const s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >>> 10);
      w[i] = (w[i - 16] + s0 + w[i - 7] + s1) >>> 0;
    }
    let [a, b, c, d, e, f, g, hh] = h;
    for (let i = 0; i < 64; i++) {
      const S1 = rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25);
      const ch = (e & f) ^ (~e & g);
      const t1 = (hh + S1 + ch + K256[i] + w[i]) >>> 0;
      const S0 = rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22);
      const maj = (a & b) ^ (a & c) ^ (b & c);
      const t2 = (S0 + maj) >>> 0;
      hh = g; g = f; f = e; e = (d + t1) >>> 0; d = c; c = b; b = a; a = (t1 + t2) >>> 0;
    }
    h[0] += a; h[1] += b; h[2] += c; h[3] += d; h[4] += e; h[5] += f; h[6] += g; h[7] += hh;
  }
  const out = new Uint8Array(32);
  const ov = new DataView(out.buffer);
  for (let i = 0; i < 8; i++) ov.setUint32(4 * i, h[i]);
  return out;
}

function utf8(text) {
  return new TextEncoder().encode(String(text));
}

function hex(bytes) {
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

// --- SeedSequence ----------------------------------------------------------------------------
const INIT_A = 0x43b0d7e5, MULT_A = 0x931e8875, INIT_B = 0x8b51f9dd, MULT_B = 0x58f38ded;
const MIX_MULT_L = 0xca01f9dd, MIX_MULT_R = 0x4973f715, POOL_SIZE = 4;

function intToUint32Words(value) {
  // numpy's _int_to_uint32_array: little-endian 32-bit words, [0] for 0.
  let n = BigInt(value);
  if (n < 0n) throw new Error("expected a non-negative integer seed");
  if (n === 0n) return [0];
  const words = [];
  while (n > 0n) {
    words.push(Number(n & 0xffffffffn));
    n >>= 32n;
  }
  return words;
}

function entropyWords(entropy) {
  if (Array.isArray(entropy)) return entropy.flatMap((v) => intToUint32Words(v));
  return intToUint32Words(entropy);
}

function seedSequenceState(entropy, nWords32) {
  const hc = [INIT_A];
  const hashmix = (value) => {
    value = (value ^ hc[0]) >>> 0;
    hc[0] = Math.imul(hc[0], MULT_A) >>> 0;
    value = Math.imul(value, hc[0]) >>> 0;
    return (value ^ (value >>> 16)) >>> 0;
  };
  const mix = (x, y) => {
    let r = (Math.imul(MIX_MULT_L, x) - Math.imul(MIX_MULT_R, y)) >>> 0;
    return (r ^ (r >>> 16)) >>> 0;
  };
  const ent = entropyWords(entropy);
  const pool = new Array(POOL_SIZE);
  for (let i = 0; i < POOL_SIZE; i++) pool[i] = hashmix(i < ent.length ? ent[i] : 0);
  for (let s = 0; s < POOL_SIZE; s++) {
    for (let d = 0; d < POOL_SIZE; d++) {
      if (s !== d) pool[d] = mix(pool[d], hashmix(pool[s]));
    }
  }
  for (let s = POOL_SIZE; s < ent.length; s++) {
    for (let d = 0; d < POOL_SIZE; d++) pool[d] = mix(pool[d], hashmix(ent[s]));
  }
  let hb = INIT_B;
  const out = new Array(nWords32);
  for (let i = 0; i < nWords32; i++) {
    let v = pool[i % POOL_SIZE];
    v = (v ^ hb) >>> 0;
    hb = Math.imul(hb, MULT_B) >>> 0;
    v = Math.imul(v, hb) >>> 0;
    out[i] = (v ^ (v >>> 16)) >>> 0;
  }
  return out;
}

// --- PCG64 -----------------------------------------------------------------------------------
const M64 = (1n << 64n) - 1n, M128 = (1n << 128n) - 1n;
const PCG_MULT = (2549297995355413924n << 64n) + 4865540595714422341n;

class PCG64 {
  constructor(entropy) {
    const w = seedSequenceState(entropy, 8);          // generate_state(4, uint64)
    const u64 = [0, 1, 2, 3].map((k) => BigInt(w[2 * k]) | (BigInt(w[2 * k + 1]) << 32n));
    const seed = (u64[0] << 64n) | u64[1];
    const inc = (u64[2] << 64n) | u64[3];
    this.state = 0n;
    this.inc = ((inc << 1n) | 1n) & M128;
    this.step();
    this.state = (this.state + seed) & M128;
    this.step();
    this.hasUint32 = false;
    this.uinteger = 0;
  }
  step() {
    this.state = (this.state * PCG_MULT + this.inc) & M128;
  }
  next64() {
    this.step();
    const hi = this.state >> 64n, lo = this.state & M64;
    const x = hi ^ lo;
    const rot = hi >> 58n;
    return ((x >> rot) | (x << ((64n - rot) & 63n))) & M64;
  }
  next32() {
    if (this.hasUint32) {
      this.hasUint32 = false;
      return this.uinteger;
    }
    const v = this.next64();
    this.hasUint32 = true;
    this.uinteger = Number(v >> 32n);
    return Number(v & 0xffffffffn);
  }
  nextDouble() {
    return Number(this.next64() >> 11n) * (1.0 / 9007199254740992.0);
  }
}

// --- Generator -------------------------------------------------------------------------------
class Generator {
  constructor(entropy) {
    this.bitgen = new PCG64(entropy);
  }
  // random_bounded_uint64(bitgen, 0, rng, 0, use_masked=false) for rng < 2**32
  bounded(rng) {
    const g = this.bitgen;
    if (rng === 0) return 0;
    if (rng > 0xffffffff) throw new Error("range above 2**32 is not needed here");
    if (rng === 0xffffffff) return g.next32();
    const excl = BigInt(rng + 1);
    let m = BigInt(g.next32()) * excl;
    let leftover = m & 0xffffffffn;
    if (leftover < excl) {
      const threshold = BigInt((0xffffffff - rng) % (rng + 1));
      while (leftover < threshold) {
        m = BigInt(g.next32()) * excl;
        leftover = m & 0xffffffffn;
      }
    }
    return Number(m >> 32n);
  }
  // random_interval(bitgen, max): masked rejection sampling
  interval(max) {
    if (max === 0) return 0;
    let mask = max;
    mask |= mask >>> 1; mask |= mask >>> 2; mask |= mask >>> 4; mask |= mask >>> 8;
    mask |= mask >>> 16;
    mask >>>= 0;
    let v;
    while ((v = (this.bitgen.next32() & mask) >>> 0) > max) { /* reject */ }
    return v;
  }
  // Generator.choice(n, size, replace=False) (Floyd's algorithm + shuffle, n <= 10000)
  choiceNoReplace(n, size) {
    if (size > n) throw new Error("cannot take a larger sample than the population");
    if (n > 10000) throw new Error("population above 10000 is not ported");
    const seen = new Set();
    const idx = [];
    for (let j = n - size; j < n; j++) {
      const val = this.bounded(j);
      const pick = seen.has(val) ? j : val;
      seen.add(pick);
      idx.push(pick);
    }
    for (let i = size - 1; i >= 1; i--) {
      const j = this.bounded(i);
      const t = idx[j]; idx[j] = idx[i]; idx[i] = t;
    }
    return idx;
  }
  // Generator.permutation(n) = shuffle(arange(n)) with random_interval
  permutation(n) {
    const arr = Array.from({ length: n }, (_, i) => i);
    for (let i = n - 1; i >= 1; i--) {
      const j = this.interval(i);
      const t = arr[j]; arr[j] = arr[i]; arr[i] = t;
    }
    return arr;
  }
  random() {
    return this.bitgen.nextDouble();
  }
  standardNormal() {
    const Z = root.VRC_ZIGGURAT || (typeof require !== "undefined" ? require("./ziggurat.js") : null);
    const g = this.bitgen;
    for (;;) {
      let r = g.next64();
      const idx = Number(r & 0xffn);
      r >>= 8n;
      const sign = Number(r & 1n);
      const rabs = (r >> 1n) & 0x000fffffffffffffn;
      let x = Number(rabs) * Z.WI[idx];
      if (sign) x = -x;
      if (rabs < Z.KI[idx]) return x;
      if (idx === 0) {
        for (;;) {
          const xx = -Z.INV_R * Math.log1p(-g.nextDouble());
          const yy = -Math.log1p(-g.nextDouble());
          if (yy + yy > xx * xx) {
            return ((rabs >> 8n) & 1n) ? -(Z.R + xx) : Z.R + xx;
          }
        }
      } else if ((Z.FI[idx - 1] - Z.FI[idx]) * g.nextDouble() + Z.FI[idx] < Math.exp(-0.5 * x * x)) {
        return x;
      }
    }
  }
  normal(loc, scale) {
    return loc + scale * this.standardNormal();
  }
}

// numpy.round / np.rint: round half to even
function rint(x) {
  const f = Math.floor(x);
  const d = x - f;
  if (d > 0.5) return f + 1;
  if (d < 0.5) return f;
  return f % 2 === 0 ? f : f + 1;
}

const API = { sha256, utf8, hex, seedSequenceState, PCG64, Generator, defaultRng: (e) => new Generator(e), rint };
root.VRC_NP = API;
if (typeof module !== "undefined" && module.exports) module.exports = API;
})(typeof window !== "undefined" ? window : globalThis);
