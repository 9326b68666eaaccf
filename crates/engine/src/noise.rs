//! Counter-based noise: every random number is a pure function of
//! (seed, purpose, step, [sub-stream], smaller tag, larger tag, image).
//!
//! Philox4x32-10 (Salmon et al., SC'11) is applied to a counter built from the two tags and the
//! periodic image, under a key derived from (seed, purpose, step). Results therefore do not depend
//! on thread count, storage order or domain decomposition (ARCHITECTURE.md, invariant 3).

use crate::particles::Tag;
use rand::RngExt;
use rand_distr::StandardNormal;
use rand_philox::{Philox, philox4x32_10, splitmix64};
use std::convert::Infallible;

/// What a noise stream is for; each purpose is an independent family of streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Pair noise ξ_ij of the solute equation, Eq. (8).
    Solute = 1,
    /// Brownian-bridge refinement of the solute noise (MODEL §4.5).
    SoluteBridge = 2,
    /// Pair noise of the momentum equation, Eqs. (26)–(27).
    Velocity = 3,
    /// Initial thermal velocities.
    InitialVelocity = 4,
    /// Split displacements, Eq. (32).
    Split = 5,
}

/// Largest tag the pair counter can encode (45 bits: 3.5×10¹³ particles ever created).
pub const MAX_TAG: Tag = (1 << 45) - 1;

/// One stream family: a Philox key for (seed, purpose, step[, node]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stream {
    key: [u32; 2],
}

impl Stream {
    /// The stream of `purpose` at `step` for `seed`.
    pub fn new(seed: u64, purpose: Purpose, step: u64) -> Self {
        let k = splitmix64(splitmix64(splitmix64(seed) ^ purpose as u64) ^ step);
        Self {
            key: [k as u32, (k >> 32) as u32],
        }
    }

    /// The Philox key of this stream.
    #[inline]
    pub fn key(&self) -> [u32; 2] {
        self.key
    }

    /// An independent sub-stream, e.g. node `node` of a Brownian-bridge tree.
    pub fn substream(self, node: u64) -> Self {
        let k0 = u64::from(self.key[0]) | (u64::from(self.key[1]) << 32);
        let k = splitmix64(k0 ^ splitmix64(node));
        Self {
            key: [k as u32, (k >> 32) as u32],
        }
    }

    /// The random stream of one pair (see [`pair_counter`]); draw normals with [`PairRng::normal`].
    #[inline]
    pub fn pair(&self, counter: u128) -> PairRng {
        PairRng(Philox::new(self.key, counter))
    }

    /// Four random words for particle `tag`, block `k`.
    #[inline]
    pub fn particle_words(&self, tag: Tag, k: u32) -> [u32; 4] {
        philox4x32_10([tag as u32, (tag >> 32) as u32, k, 0xFFFF_FFFF], self.key)
    }
}

/// Pair streams evaluated together by [`PairWords::fill`] (lane-parallel Philox).
pub const LANES: usize = 16;

/// Round multipliers and key bumps of Philox4x32 (Random123; as in `rand_philox`).
const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// Philox4x32-10 of [`LANES`] independent counters at once, structure of arrays: `c[w][l]` is
/// counter word `w` of lane `l` on entry and output word `w` on exit. Each lane computes exactly
/// `philox4x32_10` of its own counter (tested). Integer arithmetic only, so the AVX2 build of the
/// same loop (chosen at run time where the CPU has it) gives the same words.
#[inline]
fn philox_lanes(c: &mut [[u32; LANES]; 4], key: [u32; 2]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: `philox_lanes_avx2` is safe Rust whose only requirement is that the CPU
        // executes AVX2 instructions (its `#[target_feature]`); that was just detected at run
        // time. (Measured: the lanes in 256-bit registers cut the force pass's Philox cost
        // roughly in half against the SSE2 baseline, docs/performance.md.)
        unsafe { philox_lanes_avx2(c, key) };
        return;
    }
    philox_lanes_generic(c, key);
}

/// [`philox_lanes_generic`] compiled for AVX2 (8 lanes of 32 bits per register).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn philox_lanes_avx2(c: &mut [[u32; LANES]; 4], key: [u32; 2]) {
    philox_lanes_generic(c, key);
}

/// The lane loop itself, written so that the compiler vectorises the lanes.
#[inline(always)]
fn philox_lanes_generic(c: &mut [[u32; LANES]; 4], mut key: [u32; 2]) {
    let [mut x0, mut x1, mut x2, mut x3] = *c;
    for r in 0..10 {
        if r > 0 {
            key[0] = key[0].wrapping_add(PHILOX_W0);
            key[1] = key[1].wrapping_add(PHILOX_W1);
        }
        let mut n = [[0u32; LANES]; 4];
        for l in 0..LANES {
            let p0 = u64::from(x0[l]) * u64::from(PHILOX_M0);
            let p1 = u64::from(x2[l]) * u64::from(PHILOX_M1);
            n[0][l] = (p1 >> 32) as u32 ^ x1[l] ^ key[0];
            n[1][l] = x2[l].wrapping_mul(PHILOX_M1);
            n[2][l] = (p0 >> 32) as u32 ^ x3[l] ^ key[1];
            n[3][l] = x0[l].wrapping_mul(PHILOX_M0);
        }
        [x0, x1, x2, x3] = n;
    }
    *c = [x0, x1, x2, x3];
}

/// The first one or two Philox blocks of up to [`LANES`] pair streams, computed together
/// ([`PairWords::fill`]); [`PairWords::rng`] continues each lane exactly like [`Stream::pair`].
#[derive(Debug, Clone)]
pub struct PairWords {
    words: [[u32; 8]; LANES],
    counters: [u128; LANES],
    blocks: u32,
    key: [u32; 2],
}

impl Default for PairWords {
    fn default() -> Self {
        Self {
            words: [[0; 8]; LANES],
            counters: [0; LANES],
            blocks: 0,
            key: [0; 2],
        }
    }
}

impl PairWords {
    /// Compute the first `blocks` (1 or 2) blocks of the streams of `stream` at `counters`
    /// (at most [`LANES`]; lanes past `counters.len()` hold unused words).
    #[inline]
    pub fn fill(&mut self, stream: &Stream, counters: &[u128], blocks: u32) {
        debug_assert!(counters.len() <= LANES && (1..=2).contains(&blocks));
        self.key = stream.key;
        self.blocks = blocks;
        self.counters[..counters.len()].copy_from_slice(counters);
        for b in 0..blocks {
            let mut c = [[0u32; LANES]; 4];
            for (l, &ctr) in counters.iter().enumerate() {
                let k = ctr.wrapping_add(u128::from(b));
                c[0][l] = k as u32;
                c[1][l] = (k >> 32) as u32;
                c[2][l] = (k >> 64) as u32;
                c[3][l] = (k >> 96) as u32;
            }
            philox_lanes(&mut c, stream.key);
            let o = 4 * b as usize;
            for (l, w) in self.words.iter_mut().enumerate() {
                w[o..o + 4].copy_from_slice(&[c[0][l], c[1][l], c[2][l], c[3][l]]);
            }
        }
    }

    /// The stream of lane `l`.
    #[inline]
    pub fn rng(&self, l: usize) -> LaneRng<'_> {
        LaneRng {
            words: &self.words[l],
            len: 4 * self.blocks,
            pos: 0,
            key: self.key,
            counter: self.counters[l],
            extra: [0; 4],
            extra_block: 0,
        }
    }
}

/// One lane of [`PairWords`]: serves the buffered words, then (rarely: ziggurat rejections)
/// further blocks of the same stream, so its words are exactly those of [`Stream::pair`] at the
/// lane's counter (tested).
#[derive(Debug, Clone)]
pub struct LaneRng<'a> {
    words: &'a [u32; 8],
    len: u32,
    pos: u32,
    key: [u32; 2],
    counter: u128,
    extra: [u32; 4],
    /// Block (from the stream's start) held in `extra`; 0 = none (block 0 is always buffered).
    extra_block: u32,
}

impl LaneRng<'_> {
    /// Next standard normal (ziggurat), as [`PairRng::normal`].
    #[inline]
    pub fn normal(&mut self) -> f64 {
        self.sample(StandardNormal)
    }

    #[inline]
    fn word(&mut self) -> u32 {
        let p = self.pos;
        self.pos += 1;
        if p < self.len {
            self.words[p as usize & 7]
        } else {
            self.beyond(p)
        }
    }

    /// Word `p` past the buffered blocks.
    #[cold]
    fn beyond(&mut self, p: u32) -> u32 {
        let block = p / 4;
        if self.extra_block != block {
            let k = self.counter.wrapping_add(u128::from(block));
            self.extra = philox4x32_10(
                [
                    k as u32,
                    (k >> 32) as u32,
                    (k >> 64) as u32,
                    (k >> 96) as u32,
                ],
                self.key,
            );
            self.extra_block = block;
        }
        self.extra[(p % 4) as usize]
    }
}

impl rand::TryRng for LaneRng<'_> {
    type Error = Infallible;

    #[inline]
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.word())
    }

    #[inline]
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        // Same convention as `Philox::next_u64`: two consecutive words, low first.
        let lo = u64::from(self.word());
        let hi = u64::from(self.word());
        Ok(lo | (hi << 32))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(4) {
            let w = self.word().to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
        Ok(())
    }
}

/// Noise orientation and Philox counter of the pair (a, b) seen through `image` (of b, from a):
/// (+1, counter of (tag_a, tag_b, image)) if tag_a < tag_b, else (−1, counter of
/// (tag_b, tag_a, −image)). The pair noise is +ξ on the smaller tag (Eq. (8)).
#[inline]
pub fn oriented_pair_counter(tag_a: Tag, tag_b: Tag, image: [i8; 3]) -> (f64, u128) {
    if tag_a < tag_b {
        (1.0, pair_counter(tag_a, tag_b, image))
    } else {
        (
            -1.0,
            pair_counter(tag_b, tag_a, [-image[0], -image[1], -image[2]]),
        )
    }
}

/// Philox block counter of a tag pair (a < b) seen through `image` (of b, from a).
///
/// Little-endian words: [block index (0, incremented by the stream), a_lo, b_lo,
/// a_hi (13 bits) | b_hi (13 bits) << 13 | image code (0..27) << 26].
#[inline]
pub fn pair_counter(a: Tag, b: Tag, image: [i8; 3]) -> u128 {
    debug_assert!(a < b && b <= MAX_TAG);
    let code = (image[0] + 1) as u32 + 3 * (image[1] + 1) as u32 + 9 * (image[2] + 1) as u32;
    let hi = ((a >> 32) as u32 & 0x1FFF) | (((b >> 32) as u32 & 0x1FFF) << 13) | (code << 26);
    (u128::from(a as u32) << 32) | (u128::from(b as u32) << 64) | (u128::from(hi) << 96)
}

/// The private stream of one pair at one step.
#[derive(Debug, Clone)]
pub struct PairRng(Philox);

impl PairRng {
    /// Next standard normal (ziggurat).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        self.0.sample(StandardNormal)
    }
}

/// Uniform in (0, 1) from one word: (w + ½)·2⁻³².
#[inline]
pub fn unit(w: u32) -> f64 {
    (f64::from(w) + 0.5) * (1.0 / 4_294_967_296.0)
}

/// Two independent standard normals from two words (Box–Muller).
#[inline]
pub fn normal_pair(w0: u32, w1: u32) -> [f64; 2] {
    let r = (-2.0 * unit(w0).ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * unit(w1)).sin_cos();
    [r * c, r * s]
}

/// One standard normal from two words (the cosine branch of Box–Muller).
#[inline]
pub fn normal(w0: u32, w1: u32) -> f64 {
    (-2.0 * unit(w0).ln()).sqrt() * (std::f64::consts::TAU * unit(w1)).cos()
}

/// Four independent standard normals from one Philox block.
#[inline]
pub fn normals4(w: [u32; 4]) -> [f64; 4] {
    let [a, b] = normal_pair(w[0], w[1]);
    let [c, d] = normal_pair(w[2], w[3]);
    [a, b, c, d]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_seed_purpose_step_and_pair() {
        let draw = |s: Stream, a, b, img| s.pair(pair_counter(a, b, img)).normal();
        let s = Stream::new(1, Purpose::Solute, 7);
        let base = draw(s, 3, 9, [0; 3]);
        assert_ne!(base, draw(Stream::new(2, Purpose::Solute, 7), 3, 9, [0; 3]));
        assert_ne!(
            base,
            draw(Stream::new(1, Purpose::Velocity, 7), 3, 9, [0; 3])
        );
        assert_ne!(base, draw(Stream::new(1, Purpose::Solute, 8), 3, 9, [0; 3]));
        assert_ne!(base, draw(s, 3, 10, [0; 3]));
        assert_ne!(base, draw(s, 3, 9, [1, 0, 0]));
        assert_ne!(base, draw(s.substream(1), 3, 9, [0; 3]));
        assert_ne!(base, draw(s, 3 + (1 << 32), 9 + (1 << 33), [0; 3]));
        assert_eq!(base, draw(Stream::new(1, Purpose::Solute, 7), 3, 9, [0; 3]));
    }

    #[test]
    fn batched_streams_equal_plain_streams() {
        // Lane-parallel Philox and the buffered stream give the words (and normals) of the plain
        // per-pair stream, also past the buffered blocks.
        let s = Stream::new(9, Purpose::Velocity, 3);
        let counters: Vec<u128> = (0..LANES as u64 - 3)
            .map(|t| pair_counter(t, 5 * t + 1 + (t << 40), [1, -1, 0]))
            .collect();
        let mut words = PairWords::default();
        words.fill(&s, &counters, 2);
        for (l, &c) in counters.iter().enumerate() {
            let mut plain = s.pair(c);
            let mut lane = words.rng(l);
            for _ in 0..40 {
                assert_eq!(lane.normal().to_bits(), plain.normal().to_bits());
            }
            let mut block = [0u32; 4];
            block.copy_from_slice(&philox4x32_10(
                [
                    c as u32,
                    (c >> 32) as u32,
                    (c >> 64) as u32,
                    (c >> 96) as u32,
                ],
                s.key(),
            ));
            let mut one = PairWords::default();
            one.fill(&s, &counters, 1);
            let mut lane = one.rng(l);
            let got: Vec<u32> = (0..4).map(|_| lane.word()).collect();
            assert_eq!(got, block);
            let mut plain = s.pair(c);
            let mut lane = one.rng(l);
            for _ in 0..40 {
                assert_eq!(lane.normal().to_bits(), plain.normal().to_bits());
            }
        }
    }

    #[test]
    fn normals_have_unit_moments() {
        // 4×10⁵ normals: the sample mean has σ = 1.6e-3, the variance σ = 2.2e-3, the fourth
        // moment σ ≈ 1.5e-2. Tolerances are 5σ.
        let s = Stream::new(42, Purpose::Solute, 0);
        let (mut m1, mut m2, mut m4, mut n) = (0.0, 0.0, 0.0, 0.0);
        for t in 0..100_000u64 {
            let mut rng = s.pair(pair_counter(t, t + 1, [0; 3]));
            let zig = [rng.normal(), rng.normal()];
            let bm = normals4(s.particle_words(t, 0));
            for x in zig.into_iter().chain(bm.into_iter().take(2)) {
                m1 += x;
                m2 += x * x;
                m4 += x * x * x * x;
                n += 1.0;
            }
        }
        let (m1, m2, m4) = (m1 / n, m2 / n, m4 / n);
        assert!(m1.abs() < 5.0 * 1.6e-3, "mean {m1}");
        assert!((m2 - 1.0).abs() < 5.0 * 2.2e-3, "variance {m2}");
        assert!((m4 - 3.0).abs() < 5.0 * 1.5e-2, "fourth moment {m4}");
    }
}
