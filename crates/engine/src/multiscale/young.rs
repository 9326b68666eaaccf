//! The birth thermostat: Lowe–Andersen collisions on the pairs of particles that a split or merge
//! made recently (MODEL §8 [choice]).
//!
//! A merge of n fine particles into one puts n masses on one point; the pressure energy this
//! stores (≈ 8 k_BT per merge for n = 2, ≈ 28 k_BT for n = 3 in the paper's Sec. V fluid) is
//! released as kinetic energy over the next few steps and warms the coarsening zone until the
//! pair thermostat of Eq. (26) carries it off. For a while after its birth every pair (i, j) of a
//! new particle within the kernel support has its relative velocity along e_ij drawn afresh:
//!
//!   v_ij·e_ij ← ξ √(k_BT/μ_ij),   μ_ij = m_i m_j/(m_i + m_j),   ξ ~ N(0, 1),
//!
//! the change shared so that m_i v_i + m_j v_j is kept (Lowe 1999). Each collision leaves the
//! Maxwell–Boltzmann distribution of the velocities invariant at fixed positions, and the
//! dynamics leave the Gibbs distribution invariant, so the equilibrium statistics do not change;
//! only the excess a new particle's neighbourhood carries is taken away, where it arises.
//! Momentum and angular momentum are kept pair by pair.
//!
//! Determinism: pairs are taken in the order of their (smaller tag, larger tag, image); each
//! pair's normal comes from the counter stream keyed by (seed, birth purpose, step, pair).

use crate::geometry::SimBox;
use crate::kernel::KernelKind;
use crate::neighbour::PairList;
use crate::noise::{Purpose, Stream, oriented_pair_counter};
use crate::particles::{Kind, Particles};

/// What [`thermalize_young_pairs`] needs besides the particles and the pairs.
#[derive(Debug, Clone, Copy)]
pub struct BirthThermostat<'a> {
    /// The box.
    pub sim_box: &'a SimBox,
    /// The kernel (its support decides which pairs collide).
    pub kernel: KernelKind,
    /// k_BT.
    pub temperature: f64,
    /// A particle born at step b is young while `step − b < young_steps`.
    pub young_steps: u64,
    /// Run seed.
    pub seed: u64,
    /// Step number (keys the stream).
    pub step: u64,
}

/// True if particle `i` was made by a split or merge fewer than `young_steps` steps before `step`.
pub fn is_young(ps: &Particles, i: usize, step: u64, young_steps: u64) -> bool {
    let b = ps.born[i];
    b != Particles::INITIAL && b <= step && step - b < young_steps
}

/// Draw afresh the relative normal velocity of every fluid pair of `pairs` within the kernel
/// support that has a young particle (see the module docs), in place; returns the number of
/// collisions.
pub fn thermalize_young_pairs(
    ps: &mut Particles,
    pairs: &PairList,
    t: &BirthThermostat<'_>,
) -> u64 {
    if t.young_steps == 0 || t.temperature <= 0.0 {
        return 0;
    }
    let young: Vec<bool> = (0..ps.len())
        .map(|i| ps.kind[i] == Kind::Fluid && is_young(ps, i, t.step, t.young_steps))
        .collect();
    if !young.iter().any(|&y| y) {
        return 0;
    }
    // (counter, orientation-free pair: smaller-tag index, larger-tag index, e from the smaller to
    // the larger tag) of each colliding pair, sorted by counter (= by tags and image).
    let mut hits: Vec<(u128, usize, usize, [f64; 3])> = Vec::new();
    for p in 0..pairs.i.len() {
        let (i, j) = (pairs.i[p] as usize, pairs.j[p] as usize);
        if !(young[i] || young[j]) || ps.kind[i] != Kind::Fluid || ps.kind[j] != Kind::Fluid {
            continue;
        }
        let d = pairs.displacement(p, &ps.pos, t.sim_box);
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if r <= 0.0 || r >= t.kernel.support(0.5 * (ps.h[i] + ps.h[j])) {
            continue;
        }
        let (orient, counter) = oriented_pair_counter(ps.tag[i], ps.tag[j], pairs.image[p]);
        let e: [f64; 3] = std::array::from_fn(|a| d[a] / r);
        if orient > 0.0 {
            hits.push((counter, i, j, e));
        } else {
            hits.push((counter, j, i, e.map(|x| -x)));
        }
    }
    hits.sort_unstable_by_key(|h| h.0);
    let stream = Stream::new(t.seed, Purpose::Birth, t.step);
    for &(counter, a, b, e) in &hits {
        let (ma, mb) = (ps.mass[a], ps.mass[b]);
        let mu = ma * mb / (ma + mb);
        let now: f64 = (0..3).map(|k| (ps.vel[a][k] - ps.vel[b][k]) * e[k]).sum();
        let drawn = stream.pair(counter).normal() * (t.temperature / mu).sqrt();
        let dv = drawn - now;
        for k in 0..3 {
            ps.vel[a][k] += mu / ma * dv * e[k];
            ps.vel[b][k] -= mu / mb * dv * e[k];
        }
    }
    hits.len() as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::build_pairs;
    use crate::noise::normals4;
    use crate::particles::NewParticle;

    /// `n` particles within 2 of the centre of a 13³ box (all pairs inside the support of h = 6;
    /// periodic: through several images), masses alternating 100 and 300, at rest; the even tags
    /// were born at step 0.
    fn cluster(n: usize, periodic: bool) -> (Particles, PairList, SimBox) {
        let b = SimBox::new([13.0; 3], [periodic; 3]);
        let s = Stream::new(9, Purpose::Split, 0);
        let mut ps = Particles::new();
        for k in 0..n {
            let w = normals4(s.particle_words(k as u64, 0));
            let pos = std::array::from_fn(|a| 5.0 + w[a].clamp(-2.0, 2.0));
            let p = NewParticle {
                kind: Kind::Fluid,
                pos,
                vel: [0.0; 3],
                mass: if k % 2 == 0 { 100.0 } else { 300.0 },
                phi: 0.5,
                h: 6.0,
                group: 0,
            };
            if k % 2 == 0 {
                ps.push_born(p, 0);
            } else {
                ps.push(p);
            }
        }
        let pairs = build_pairs(&ps.pos, &vec![12.0; n], &b).unwrap();
        (ps, pairs, b)
    }

    fn thermostat(b: &SimBox, step: u64) -> BirthThermostat<'_> {
        BirthThermostat {
            sim_box: b,
            kernel: KernelKind::CubicSpline,
            temperature: 1.0,
            young_steps: u64::MAX,
            seed: 3,
            step,
        }
    }

    /// Momentum is kept to round-off, and pairs of two initial particles are left alone.
    #[test]
    fn collisions_keep_momentum_and_skip_pairs_without_a_young_particle() {
        let (mut ps, pairs, b) = cluster(12, false);
        let collisions = thermalize_young_pairs(&mut ps, &pairs, &thermostat(&b, 1));
        // 6 young (even tags) of 12: every pair but the 15 among the 6 initial ones.
        assert_eq!(collisions, 66 - 15);
        let p = ps.momentum();
        let scale: f64 = (0..ps.len())
            .map(|i| ps.mass[i] * ps.vel[i].iter().map(|v| v.abs()).sum::<f64>())
            .sum();
        assert!(scale > 0.0);
        assert!(p.iter().all(|x| x.abs() < 1e-14 * scale), "{p:?}");
        let none = BirthThermostat {
            young_steps: 1,
            ..thermostat(&b, 5)
        };
        let before = ps.vel.clone();
        assert_eq!(thermalize_young_pairs(&mut ps, &pairs, &none), 0);
        assert_eq!(ps.vel, before);
    }

    /// The result depends on tags, not on storage order.
    #[test]
    fn collisions_do_not_depend_on_storage_order() {
        let (mut ps, pairs, b) = cluster(10, false);
        let mut shuffled = ps.clone();
        let order: Vec<usize> = (0..10).rev().collect();
        shuffled.permute(&order);
        let pairs2 = build_pairs(&shuffled.pos, &[12.0; 10], &b).unwrap();
        for step in 1..4 {
            thermalize_young_pairs(&mut ps, &pairs, &thermostat(&b, step));
            thermalize_young_pairs(&mut shuffled, &pairs2, &thermostat(&b, step));
        }
        for (k, &i) in order.iter().enumerate() {
            assert_eq!(shuffled.vel[k], ps.vel[i]);
        }
    }

    /// Repeated collisions of a periodic cluster (all pairs young; angular momentum is not kept
    /// through the images) reach the Maxwell distribution at fixed total momentum P = 0: then
    /// ⟨½ m_i v_i²⟩ = (3/2) k_BT (1 − m_i/M), so ⟨Σ ½ m v²⟩ = (3N − 3)/2 k_BT and the light
    /// particles hold Σ_light (1 − m_i/M)/(N − 1) of it. The error of the mean is taken from 20
    /// batch means of 200 steps each (the kinetic energy decorrelates within a few steps); the
    /// checks are at 4 of those.
    #[test]
    fn collisions_reach_the_maxwell_distribution() {
        let n = 16;
        let (mut ps, pairs, b) = cluster(n, true);
        for i in 0..n {
            ps.born[i] = 0;
        }
        let ke = |ps: &Particles, heavy: bool| -> f64 {
            (0..ps.len())
                .filter(|&i| (ps.mass[i] > 200.0) == heavy)
                .map(|i| 0.5 * ps.mass[i] * ps.vel[i].iter().map(|v| v * v).sum::<f64>())
                .sum()
        };
        for step in 1..=100 {
            thermalize_young_pairs(&mut ps, &pairs, &thermostat(&b, step));
        }
        let (batches, per) = (20, 200);
        let mut means = Vec::new();
        let (mut light, mut heavy) = (0.0, 0.0);
        for k in 0..batches {
            let mut sum = 0.0;
            for s in 0..per {
                thermalize_young_pairs(
                    &mut ps,
                    &pairs,
                    &thermostat(&b, 101 + (k * per + s) as u64),
                );
                let (l, h) = (ke(&ps, false), ke(&ps, true));
                sum += l + h;
                light += l;
                heavy += h;
            }
            means.push(sum / per as f64);
        }
        let mean = means.iter().sum::<f64>() / batches as f64;
        let var = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (batches - 1) as f64;
        let err = (var / batches as f64).sqrt();
        let expect = 0.5 * (3 * n - 3) as f64;
        assert!(err < 0.02 * expect, "error of the mean {err}");
        assert!(
            (mean - expect).abs() < 4.0 * err,
            "⟨KE⟩ = {mean} ± {err}, expected {expect}"
        );
        let total: f64 = ps.mass.iter().sum();
        let light_dof: f64 = ps
            .mass
            .iter()
            .filter(|&&m| m < 200.0)
            .map(|m| 1.0 - m / total)
            .sum();
        let share = light / (light + heavy);
        let expect_share = light_dof / (n - 1) as f64;
        assert!(
            (share - expect_share).abs() < 4.0 * err / expect,
            "light share {share}, expected {expect_share}"
        );
    }
}
