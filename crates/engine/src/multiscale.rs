//! Multiscale: resolution interfaces, particle split (Eq. (32)) and merge (Eq. (33)) (MODEL §8).
//!
//! Along an interface's axis the zones are, from the fine side to the coarse side:
//! fine bulk | refining | overlap | coarsening | coarse bulk, with the overlap centred on the
//! interface centre. A coarse particle (mass n m_1) in the refining zone or beyond on the fine side
//! splits into n daughters of mass m_1 at r + Δr_k (Σ Δr_k = 0, so the centre of mass is kept),
//! with the parent's velocity and φ. A fine particle in the coarsening zone or beyond merges with
//! its n − 1 nearest still-unpaired fine particles within its support into one coarse particle
//! with the summed mass and the mass-weighted position, velocity and φ. Mass, momentum and solute
//! are conserved exactly (to round-off) by every operation.
//!
//! Choices (MODEL §8 leaves them open):
//! - a daughter must not land in the coarsening zone (it would be merged back at once): the
//!   normal components of the n displacements are scaled down together until none does (Σ Δr_k = 0
//!   is kept); each such split is counted (`clipped`);
//! - n > 2: n displacements uniform in the ball of radius h, minus their mean;
//! - a merge candidate without n − 1 partners within its support waits (counted);
//! - daughters get h/n^{1/3}, merged particles n^{1/3} × the mass-weighted mean h (a variable
//!   smoothing length then adapts them at the next density pass).
//!
//! Determinism: candidates are taken in tag order; a split's displacements come from the counter
//! stream keyed by (seed, split purpose, step, parent tag); partners are the nearest unpaired fine
//! particles (ties by tag). Nothing depends on storage order or thread count.

use crate::geometry::SimBox;
use crate::kernel::KernelKind;
use crate::neighbour::PairList;
use crate::noise::{Purpose, Stream, normals4, unit};
use crate::particles::{Kind, NewParticle, Particles};
use crate::spec::InterfaceSpec;

/// Where a particle is relative to an interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Zone {
    /// Beyond the refining zone on the fine side.
    FineBulk,
    /// Coarse particles split here.
    Refining,
    /// Both kinds coexist.
    Overlap,
    /// Fine particles merge here.
    Coarsening,
    /// Beyond the coarsening zone on the coarse side.
    CoarseBulk,
}

/// Signed coordinate of position `x` (along the interface axis) from the interface centre,
/// positive towards the coarse side; minimum image along periodic axes.
pub fn coarse_coordinate(iface: &InterfaceSpec, x: f64, sim_box: &SimBox) -> f64 {
    let ax = iface.axis;
    let mut d = x - iface.center;
    if sim_box.periodic[ax] {
        let l = sim_box.lengths[ax];
        d -= l * (d / l).round();
    }
    if iface.fine_below { d } else { -d }
}

/// The zone of coarse coordinate `u` (see [`coarse_coordinate`]).
pub fn zone(iface: &InterfaceSpec, u: f64) -> Zone {
    let [wr, wo, wc] = iface.widths;
    if u < -0.5 * wo - wr {
        Zone::FineBulk
    } else if u < -0.5 * wo {
        Zone::Refining
    } else if u <= 0.5 * wo {
        Zone::Overlap
    } else if u <= 0.5 * wo + wc {
        Zone::Coarsening
    } else {
        Zone::CoarseBulk
    }
}

/// The interface nearest to position `r` (smallest |u|) and the coarse coordinate there.
pub fn nearest_interface(
    interfaces: &[InterfaceSpec],
    r: [f64; 3],
    sim_box: &SimBox,
) -> Option<(usize, f64)> {
    interfaces
        .iter()
        .enumerate()
        .map(|(k, f)| (k, coarse_coordinate(f, r[f.axis], sim_box)))
        .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
}

/// What one split/merge pass did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SplitMergeReport {
    /// Coarse particles split.
    pub splits: u64,
    /// Merges performed (each makes one coarse particle from n fine ones).
    pub merges: u64,
    /// Splits whose displacements were shortened along the normal to keep the daughters out of
    /// the coarsening zone.
    pub clipped: u64,
    /// Merge candidates that found fewer than n − 1 partners within their support.
    pub waiting: u64,
}

/// A change of the particle set: remove `remove` (storage indices), add `add`, each new particle
/// with the storage indices and weights its carried quantities (accelerations, rates) come from.
#[derive(Debug, Clone, Default)]
pub struct Changes {
    /// Storage indices to remove (sorted, unique).
    pub remove: Vec<usize>,
    /// New particles and where their carried state comes from: (index, weight) with Σ weight = 1.
    pub add: Vec<(NewParticle, Vec<(usize, f64)>)>,
}

impl Changes {
    /// True if nothing changes.
    pub fn is_empty(&self) -> bool {
        self.remove.is_empty() && self.add.is_empty()
    }
}

/// Decide the splits and merges for the current state (MODEL §8); the particles are not changed
/// here — apply the result with [`apply_changes`].
pub fn plan(
    particles: &Particles,
    pairs: &PairList,
    interfaces: &[InterfaceSpec],
    sim_box: &SimBox,
    kernel: KernelKind,
    seed: u64,
    step: u64,
) -> (Changes, SplitMergeReport) {
    let mut report = SplitMergeReport::default();
    let mut changes = Changes::default();
    if interfaces.is_empty() {
        return (changes, report);
    }
    let ps = particles;
    let n = ps.len();
    let order = ps.indices_by_tag();
    let stream = Stream::new(seed, Purpose::Split, step);
    let mut used = vec![false; n];
    // Splits.
    for &i in &order {
        if ps.kind[i] != Kind::Fluid {
            continue;
        }
        let Some((k, u)) = nearest_interface(interfaces, ps.pos[i], sim_box) else {
            continue;
        };
        let f = &interfaces[k];
        if ps.mass[i] != f.coarse_mass() || !matches!(zone(f, u), Zone::Refining | Zone::FineBulk) {
            continue;
        }
        let parts = f.split as usize;
        let h = ps.h[i];
        let mut dr = split_displacements(&stream, ps.tag[i], parts, h);
        // Keep the daughters out of the coarsening zone: u + s·Δu_k ≤ w_o/2 for all k.
        let dir = if f.fine_below { 1.0 } else { -1.0 };
        let limit = 0.5 * f.widths[1] - u;
        let worst = dr.iter().map(|d| dir * d[f.axis]).fold(f64::MIN, f64::max);
        if worst > limit {
            let s = (limit / worst).max(0.0) * (1.0 - 1e-9);
            for d in &mut dr {
                d[f.axis] *= s;
            }
            report.clipped += 1;
        }
        let h_d = h / f64::from(f.split).cbrt();
        for d in &dr {
            let pos = std::array::from_fn(|a| ps.pos[i][a] + d[a]);
            changes.add.push((
                NewParticle {
                    kind: Kind::Fluid,
                    pos: sim_box.wrap(pos),
                    vel: ps.vel[i],
                    mass: f.fine_mass,
                    phi: ps.phi[i],
                    h: h_d,
                    group: ps.group[i],
                },
                vec![(i, 1.0)],
            ));
        }
        changes.remove.push(i);
        used[i] = true;
        report.splits += 1;
    }
    // Merges.
    let inc = &pairs.incidence;
    for &i in &order {
        if used[i] || ps.kind[i] != Kind::Fluid {
            continue;
        }
        let Some((k, u)) = nearest_interface(interfaces, ps.pos[i], sim_box) else {
            continue;
        };
        let f = &interfaces[k];
        if ps.mass[i] != f.fine_mass || !matches!(zone(f, u), Zone::Coarsening | Zone::CoarseBulk) {
            continue;
        }
        let support = kernel.support(ps.h[i]);
        // Unpaired fine neighbours within the support, nearest first (ties by tag).
        let mut cand: Vec<(f64, u64, usize, [f64; 3])> = inc
            .of(i)
            .iter()
            .filter_map(|&e| {
                let p = (e >> 1) as usize;
                let j = if e & 1 == 0 {
                    pairs.j[p] as usize
                } else {
                    pairs.i[p] as usize
                };
                if used[j] || ps.kind[j] != Kind::Fluid || ps.mass[j] != f.fine_mass {
                    return None;
                }
                let d = sim_box.min_image(ps.pos[j], ps.pos[i]);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                (r < support).then_some((r, ps.tag[j], j, d))
            })
            .collect();
        cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        cand.dedup_by_key(|c| c.2);
        let need = f.split as usize - 1;
        if cand.len() < need {
            report.waiting += 1;
            continue;
        }
        let members: Vec<(usize, [f64; 3])> = std::iter::once((i, [0.0; 3]))
            .chain(cand.iter().take(need).map(|c| (c.2, c.3)))
            .collect();
        let m_tot: f64 = members.iter().map(|&(j, _)| ps.mass[j]).sum();
        let mut shift = [0.0; 3];
        let mut vel = [0.0; 3];
        let (mut phi, mut h) = (0.0, 0.0);
        for &(j, d) in &members {
            let w = ps.mass[j] / m_tot;
            for a in 0..3 {
                shift[a] += w * d[a];
                vel[a] += ps.mass[j] * ps.vel[j][a];
            }
            phi += ps.mass[j] * ps.phi[j];
            h += w * ps.h[j];
        }
        let pos = std::array::from_fn(|a| ps.pos[i][a] + shift[a]);
        let weights: Vec<(usize, f64)> = members
            .iter()
            .map(|&(j, _)| (j, ps.mass[j] / m_tot))
            .collect();
        for &(j, _) in &members {
            used[j] = true;
            changes.remove.push(j);
        }
        changes.add.push((
            NewParticle {
                kind: Kind::Fluid,
                pos: sim_box.wrap(pos),
                vel: vel.map(|p| p / m_tot),
                mass: m_tot,
                phi: phi / m_tot,
                h: h * f64::from(f.split).cbrt(),
                group: ps.group[i],
            },
            weights,
        ));
        report.merges += 1;
    }
    changes.remove.sort_unstable();
    (changes, report)
}

/// Eq. (32): n displacements of a split of the particle `tag`, uniform in the ball of radius `h`;
/// for n = 2 the pair ±Δr, for n > 2 n draws minus their mean (Σ Δr_k = 0).
fn split_displacements(stream: &Stream, tag: u64, n: usize, h: f64) -> Vec<[f64; 3]> {
    let draw = |k: usize| -> [f64; 3] {
        let g = normals4(stream.particle_words(tag, 2 * k as u32));
        let w = stream.particle_words(tag, 2 * k as u32 + 1);
        let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt().max(1e-300);
        let r = h * unit(w[0]).cbrt();
        [r * g[0] / norm, r * g[1] / norm, r * g[2] / norm]
    };
    if n == 2 {
        let d = draw(0);
        return vec![d, d.map(|x| -x)];
    }
    let mut ds: Vec<[f64; 3]> = (0..n).map(draw).collect();
    let mean: [f64; 3] = std::array::from_fn(|a| ds.iter().map(|d| d[a]).sum::<f64>() / n as f64);
    for d in &mut ds {
        for a in 0..3 {
            d[a] -= mean[a];
        }
    }
    ds
}

/// Apply `changes` to the particles and to every per-particle array the caller carries
/// (`carried`: accelerations and the like, combined with the weights of [`Changes::add`]). Kept
/// particles keep their relative storage order; new ones are appended in plan order, with fresh
/// tags.
pub fn apply_changes(
    particles: &mut Particles,
    carried: &mut [&mut Vec<[f64; 3]>],
    rates: &mut [&mut Vec<f64>],
    changes: &Changes,
) {
    let n = particles.len();
    // New particles' carried values, computed before anything moves.
    let new3: Vec<Vec<[f64; 3]>> = carried
        .iter()
        .map(|v| {
            changes
                .add
                .iter()
                .map(|(_, w)| {
                    let mut s = [0.0; 3];
                    for &(j, x) in w {
                        for a in 0..3 {
                            s[a] += x * v[j][a];
                        }
                    }
                    s
                })
                .collect()
        })
        .collect();
    let new1: Vec<Vec<f64>> = rates
        .iter()
        .map(|v| {
            changes
                .add
                .iter()
                .map(|(_, w)| w.iter().map(|&(j, x)| x * v[j]).sum())
                .collect()
        })
        .collect();
    let mut keep = vec![true; n];
    for &i in &changes.remove {
        keep[i] = false;
    }
    particles.retain_mask(&keep);
    for (v, add) in carried.iter_mut().zip(new3) {
        retain(v, &keep);
        v.extend(add);
    }
    for (v, add) in rates.iter_mut().zip(new1) {
        retain(v, &keep);
        v.extend(add);
    }
    for (p, _) in &changes.add {
        particles.push(*p);
    }
}

fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    v.retain(|_| {
        let r = keep[k];
        k += 1;
        r
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iface() -> InterfaceSpec {
        InterfaceSpec {
            axis: 2,
            center: 50.0,
            widths: [3.0, 3.0, 3.0],
            fine_below: true,
            fine_mass: 100.0,
            split: 2,
        }
    }

    #[test]
    fn zones_are_ordered_from_fine_to_coarse() {
        let f = iface();
        let b = SimBox::new([10.0, 10.0, 100.0], [true; 3]);
        let z = |x: f64| zone(&f, coarse_coordinate(&f, x, &b));
        assert_eq!(z(40.0), Zone::FineBulk);
        assert_eq!(z(47.0), Zone::Refining);
        assert_eq!(z(50.0), Zone::Overlap);
        assert_eq!(z(52.0), Zone::Coarsening);
        assert_eq!(z(60.0), Zone::CoarseBulk);
        let g = InterfaceSpec {
            fine_below: false,
            ..f
        };
        assert_eq!(zone(&g, coarse_coordinate(&g, 40.0, &b)), Zone::CoarseBulk);
        // Periodic minimum image: 99 is 51 below the centre, i.e. 49 above it.
        assert_eq!(coarse_coordinate(&f, 99.0, &b), 49.0);
    }

    #[test]
    fn split_displacements_sum_to_zero_and_stay_in_the_ball() {
        let s = Stream::new(3, Purpose::Split, 9);
        for n in [2, 3, 4] {
            let d = split_displacements(&s, 17, n, 7.5);
            assert_eq!(d.len(), n);
            for a in 0..3 {
                let sum: f64 = d.iter().map(|x| x[a]).sum();
                assert!(sum.abs() < 1e-12, "n = {n}: Σ = {sum}");
            }
            if n == 2 {
                let r = (d[0][0].powi(2) + d[0][1].powi(2) + d[0][2].powi(2)).sqrt();
                assert!(r <= 7.5);
            }
        }
        // Same key, same draw: independent of anything else.
        assert_eq!(
            split_displacements(&s, 17, 2, 7.5),
            split_displacements(&s, 17, 2, 7.5)
        );
    }
}
