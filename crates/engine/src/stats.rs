//! Accumulators of φ statistics per mass group, with block averages for sampling errors.
//!
//! Writers and analyzers read the state and never change it. A group is the set of fluid particles
//! of one mass (compared with exact bit equality, as masses are copied, never recomputed).

use crate::particles::{Kind, Particles};

/// Sums over one block of samples.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Block {
    n: f64,
    s1: f64,
    s2: f64,
}

/// A fixed-range histogram.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Counts per bin.
    pub counts: Vec<u64>,
    /// Samples that fell outside [lo, hi).
    pub outside: u64,
}

impl Histogram {
    /// An empty histogram with `bins` bins over [lo, hi).
    pub fn new(lo: f64, hi: f64, bins: usize) -> Self {
        Self {
            lo,
            hi,
            counts: vec![0; bins.max(1)],
            outside: 0,
        }
    }

    /// Add one value.
    pub fn add(&mut self, x: f64) {
        let b = ((x - self.lo) / (self.hi - self.lo) * self.counts.len() as f64).floor();
        if b >= 0.0 && (b as usize) < self.counts.len() {
            self.counts[b as usize] += 1;
        } else {
            self.outside += 1;
        }
    }

    /// Bin width.
    pub fn width(&self) -> f64 {
        (self.hi - self.lo) / self.counts.len() as f64
    }

    /// Centre of bin `k`.
    pub fn center(&self, k: usize) -> f64 {
        self.lo + (k as f64 + 0.5) * self.width()
    }

    /// Probability density of bin `k` (normalised by all samples, inside and outside).
    pub fn density(&self, k: usize) -> f64 {
        let total = self.counts.iter().sum::<u64>() + self.outside;
        if total == 0 {
            0.0
        } else {
            self.counts[k] as f64 / (total as f64 * self.width())
        }
    }
}

/// φ statistics of one mass group.
#[derive(Debug, Clone)]
pub struct GroupAccumulator {
    /// Particle mass of the group.
    pub mass: f64,
    blocks: Vec<Block>,
    /// Histogram of φ over all samples.
    pub histogram: Histogram,
    last_count: usize,
}

/// Final statistics of one group.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupResult {
    /// Particle mass.
    pub mass: f64,
    /// Particles in the group (at the last sample).
    pub count: usize,
    /// Mean φ over all samples and particles.
    pub phi_mean: f64,
    /// Standard error of the mean, from block averages.
    pub phi_mean_stderr: f64,
    /// ⟨φ²⟩ − ⟨φ⟩² over all samples and particles.
    pub phi_variance: f64,
    /// Standard error of the variance, from block averages.
    pub phi_variance_stderr: f64,
    /// Number of blocks that had samples.
    pub blocks: usize,
    /// The histogram.
    pub histogram: Histogram,
}

/// Per-group φ statistics over a run with a known number of samples.
#[derive(Debug, Clone)]
pub struct PhiStats {
    /// Groups in order of first appearance of their mass (by tag order at creation).
    pub groups: Vec<GroupAccumulator>,
    total_samples: u64,
    taken: u64,
}

impl PhiStats {
    /// Number of blocks for the block-average error estimate.
    pub const BLOCKS: usize = 32;

    /// Accumulators for the masses present in `particles`, for `total_samples` samples; each group's
    /// histogram range comes from `range(mass)` with `bins` bins.
    pub fn new(
        particles: &Particles,
        total_samples: u64,
        bins: usize,
        range: impl Fn(f64) -> (f64, f64),
    ) -> Self {
        let mut masses: Vec<f64> = Vec::new();
        for i in particles.indices_by_tag() {
            if particles.kind[i] == Kind::Fluid && !masses.contains(&particles.mass[i]) {
                masses.push(particles.mass[i]);
            }
        }
        let groups = masses
            .into_iter()
            .map(|mass| {
                let (lo, hi) = range(mass);
                GroupAccumulator {
                    mass,
                    blocks: vec![Block::default(); Self::BLOCKS],
                    histogram: Histogram::new(lo, hi, bins),
                    last_count: 0,
                }
            })
            .collect();
        Self {
            groups,
            total_samples: total_samples.max(1),
            taken: 0,
        }
    }

    /// Record one sample of every fluid particle's φ.
    pub fn sample(&mut self, particles: &Particles) {
        let block = ((self.taken as u128 * Self::BLOCKS as u128 / self.total_samples as u128)
            as usize)
            .min(Self::BLOCKS - 1);
        for g in &mut self.groups {
            g.last_count = 0;
        }
        for i in particles.fluid_indices() {
            let m = particles.mass[i];
            if let Some(g) = self.groups.iter_mut().find(|g| g.mass == m) {
                let phi = particles.phi[i];
                let b = &mut g.blocks[block];
                b.n += 1.0;
                b.s1 += phi;
                b.s2 += phi * phi;
                g.histogram.add(phi);
                g.last_count += 1;
            }
        }
        self.taken += 1;
    }

    /// Samples taken so far.
    pub fn samples(&self) -> u64 {
        self.taken
    }

    /// Final statistics per group.
    pub fn results(&self) -> Vec<GroupResult> {
        self.groups.iter().map(GroupAccumulator::result).collect()
    }
}

impl GroupAccumulator {
    fn result(&self) -> GroupResult {
        let tot = self.blocks.iter().fold(Block::default(), |a, b| Block {
            n: a.n + b.n,
            s1: a.s1 + b.s1,
            s2: a.s2 + b.s2,
        });
        let mean = tot.s1 / tot.n;
        let var = tot.s2 / tot.n - mean * mean;
        let used: Vec<&Block> = self.blocks.iter().filter(|b| b.n > 0.0).collect();
        let nb = used.len();
        let stderr = |f: &dyn Fn(&Block) -> f64, centre: f64| -> f64 {
            if nb < 2 {
                return f64::NAN;
            }
            let ss: f64 = used.iter().map(|b| (f(b) - centre).powi(2)).sum();
            (ss / (nb as f64 - 1.0) / nb as f64).sqrt()
        };
        // Block variance about the block's own mean, compared with the pooled variance.
        let block_var = |b: &Block| {
            let m = b.s1 / b.n;
            b.s2 / b.n - m * m
        };
        GroupResult {
            mass: self.mass,
            count: self.last_count,
            phi_mean: mean,
            phi_mean_stderr: stderr(&|b| b.s1 / b.n, mean),
            phi_variance: var,
            phi_variance_stderr: stderr(&block_var, var),
            blocks: nb,
            histogram: self.histogram.clone(),
        }
    }
}
