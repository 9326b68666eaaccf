//! Deterministic pseudo-random numbers for tests and examples (positions scattered in a box,
//! random fields): a 64-bit linear congruential generator (Knuth's MMIX constants), small and
//! reproducible everywhere. Not for physics: the noise of a run comes from [`crate::noise`].

/// A uniform generator on [0, 1) with 53 random bits per draw.
#[derive(Debug, Clone)]
pub struct Uniform(u64);

impl Uniform {
    /// The generator started from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next draw in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A point uniform in `[0, l[0]) × [0, l[1]) × [0, l[2])`.
    pub fn point(&mut self, l: [f64; 3]) -> [f64; 3] {
        let x = self.next_f64();
        let y = self.next_f64();
        let z = self.next_f64();
        [l[0] * x, l[1] * y, l[2] * z]
    }
}
