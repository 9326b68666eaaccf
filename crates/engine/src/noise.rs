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
