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
//! - with a variable smoothing length a new particle gets the h that the update of MODEL §2
//!   settles at around it ([`energy::settled_h`]; h/n^{1/3} or n^{1/3} h̄ are 17–34 % off and make
//!   the density jump twice); with a fixed one daughters get h/n^{1/3} and merged particles
//!   n^{1/3} × the mass-weighted mean h;
//! - [`SplitPlacement::Boltzmann`] (the default) also places a merged particle at one of K spots
//!   within [`MERGE_BALL`]·h of the centre of mass, chosen ∝ exp(−ΔU/k_BT), and redraws every new
//!   particle's centre-of-mass velocity from the Maxwell distribution about the local flow, the
//!   momentum change going to its neighbours (`thermalize_at_birth`: particles that cross into a
//!   zone are hot).
//!
//! Determinism: candidates are taken in tag order; a split's displacements come from the counter
//! stream keyed by (seed, split purpose, step, parent tag); partners are the nearest unpaired fine
//! particles (ties by tag). Nothing depends on storage order or thread count.

pub mod energy;

use crate::geometry::SimBox;
use crate::kernel::KernelKind;
use crate::neighbour::PairList;
use crate::noise::{Purpose, Stream, normals4, unit};
use crate::particles::{Kind, NewParticle, Particles};
use crate::spec::{Eos, InterfaceSpec, SplitPlacement};
use energy::{Added, EnergyContext, Locality, Placed, Surroundings, delta_u, settled_h};
use std::collections::BTreeMap;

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
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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
    /// Σ ΔU of the placements chosen by the splits: the conservative energy they put in.
    pub energy: f64,
    /// Σ ΔU of the placements chosen by the merges (the centre of mass with the paper's rule).
    pub merge_energy: f64,
}

/// A change of the particle set: remove `remove` (storage indices), add `add`, each new particle
/// with the storage indices and weights its carried quantities (accelerations, rates) come from.
#[derive(Debug, Clone, Default)]
pub struct Changes {
    /// Storage indices to remove (sorted, unique).
    pub remove: Vec<usize>,
    /// New particles and where their carried state comes from: (index, weight) with Σ weight = 1.
    pub add: Vec<(NewParticle, Vec<(usize, f64)>)>,
    /// New velocities of kept particles (storage indices before the change).
    pub velocities: Vec<(usize, [f64; 3])>,
}

impl Changes {
    /// True if nothing changes.
    pub fn is_empty(&self) -> bool {
        self.remove.is_empty() && self.add.is_empty() && self.velocities.is_empty()
    }
}

/// What [`plan`] needs besides the particles.
#[derive(Debug, Clone, Copy)]
pub struct PlanContext<'a> {
    /// The pair list of the current positions (merge partners are searched in it).
    pub pairs: &'a PairList,
    /// The interfaces.
    pub interfaces: &'a [InterfaceSpec],
    /// The box.
    pub sim_box: &'a SimBox,
    /// The kernel.
    pub kernel: KernelKind,
    /// The equation of state (energy of a split placement).
    pub eos: &'a Eos,
    /// k_BT (Boltzmann placement, Maxwell velocities of daughters).
    pub temperature: f64,
    /// h_0 of a variable smoothing length (MODEL §2), `None` for fixed h: new particles then get
    /// the h the update settles at ([`energy::settled_h`]) instead of h/n^(1/3) or n^(1/3) h̄.
    pub variable_h0: Option<f64>,
    /// Run seed.
    pub seed: u64,
    /// Step number (keys the split stream).
    pub step: u64,
    /// The largest h of the whole system (walls included).
    pub h_widest: f64,
    /// The smallest h of the whole system.
    pub h_min: f64,
}

/// The largest and the smallest h of `ps` ([`PlanContext::h_widest`], [`PlanContext::h_min`] of
/// a one-process pass).
pub fn h_extent(ps: &Particles) -> (f64, f64) {
    h_extent_of(&ps.h)
}

/// The largest and the smallest of the smoothing lengths `h`.
pub fn h_extent_of(h: &[f64]) -> (f64, f64) {
    h.iter()
        .fold((0.0, f64::INFINITY), |(hi, lo), &h| (hi.max(h), lo.min(h)))
}

/// Whether particle `i` of `ps` is a candidate of the pass: a fluid particle in a zone it must
/// leave — a coarse one in the refining zone or beyond on the fine side (it splits), a fine one in
/// the coarsening zone or beyond (it merges). Its interface then.
pub fn candidate<'f>(
    ps: &Particles,
    i: usize,
    interfaces: &'f [InterfaceSpec],
    sim_box: &SimBox,
) -> Option<(&'f InterfaceSpec, bool)> {
    if ps.kind[i] != Kind::Fluid {
        return None;
    }
    let (k, u) = nearest_interface(interfaces, ps.pos[i], sim_box)?;
    let f = &interfaces[k];
    let z = zone(f, u);
    if ps.mass[i] == f.fine_mass && matches!(z, Zone::Coarsening | Zone::CoarseBulk) {
        Some((f, true))
    } else if ps.mass[i] == f.coarse_mass() && matches!(z, Zone::Refining | Zone::FineBulk) {
        Some((f, false))
    } else {
        None
    }
}

/// How far from its candidates [`plan`] reads particles, at most, with `h_widest` the largest h:
/// the locality radius of the pass (a split's ball, ≤ [`BOLTZMANN_BALL`]·h, or a merge's reach,
/// two supports to the members' centre of mass + [`MERGE_BALL`]·h, each + one support for the
/// densities it changes) and one support more (those densities' own neighbours), bounded by
/// 4 supports + h. A decomposed run gathers every particle within it of a candidate, and the
/// pass over them decides what the pass over the whole system does.
pub fn influence_radius(h_widest: f64, kernel: KernelKind) -> f64 {
    (4.0 * kernel.support(h_widest) + h_widest) * (1.0 + 1e-9)
}

/// Decide the splits and merges for the current state (MODEL §8); the particles are not changed
/// here — apply the result with [`apply_changes`].
///
/// Each split's ΔU (reported; the weights of a [`SplitPlacement::Boltzmann`] choice) is computed
/// against the state before the pass (another split of the same step nearby is not seen; such
/// splits are rare).
pub fn plan(particles: &Particles, ctx: &PlanContext<'_>) -> (Changes, SplitMergeReport) {
    let mut report = SplitMergeReport::default();
    let mut changes = Changes::default();
    let interfaces = ctx.interfaces;
    if interfaces.is_empty() {
        return (changes, report);
    }
    let ps = particles;
    let sim_box = ctx.sim_box;
    let n = ps.len();
    let in_zone = |i: usize, fine: bool| -> Option<&InterfaceSpec> {
        candidate(ps, i, interfaces, sim_box).and_then(|(f, merges)| (merges == fine).then_some(f))
    };
    // Most steps have no particle in a zone it must leave: nothing to plan, nothing allocated.
    if !(0..n).any(|i| in_zone(i, false).is_some() || in_zone(i, true).is_some()) {
        return (changes, report);
    }
    let order = ps.indices_by_tag();
    let splits: Vec<(usize, &InterfaceSpec)> = order
        .iter()
        .filter_map(|&i| Some((i, in_zone(i, false)?)))
        .collect();
    // The densities a split can change: every particle within its ball (radius r) plus the
    // widest kernel support.
    let h_widest = ctx.h_widest;
    let wide = ctx.kernel.support(h_widest);
    let reach = |r: f64| r + wide;
    let ball = |i: usize, f: &InterfaceSpec| match f.placement {
        SplitPlacement::Paper => ps.h[i],
        SplitPlacement::Boltzmann => BOLTZMANN_BALL * ps.h[i],
    };
    // The densities a merge can change: the particles within the widest support of its members
    // or of the merged particle, which lies within MERGE_BALL·h of the members' centre of mass
    // at distance `spread` from the farthest member.
    let merge_reach = |spread: f64| spread + MERGE_BALL * h_widest + wide;
    let merges: Vec<(usize, &InterfaceSpec)> = order
        .iter()
        .filter_map(|&i| Some((i, in_zone(i, true)?)))
        .collect();
    let locality = splits
        .iter()
        .map(|&(i, f)| reach(ball(i, f)))
        // A merge: its members lie within 2 supports of their centre of mass (see below).
        .chain((!merges.is_empty()).then_some(merge_reach(2.0 * wide)))
        .reduce(f64::max)
        .map(|r| Locality::new(ps, sim_box, r));
    // The range a settled h of a new particle is kept in (its neighbours are found within the
    // support of the widest h).
    let h_range = (0.5 * ctx.h_min, h_widest);
    let energy = EnergyContext {
        particles: ps,
        sim_box,
        kernel: ctx.kernel,
        eos: ctx.eos,
    };
    let stream = Stream::new(ctx.seed, Purpose::Split, ctx.step);
    let mut used = vec![false; n];
    // Positions of the particles this pass has added so far (the later settled h see them).
    let mut placed = locality.as_ref().map(|loc| Placed::new(loc, sim_box));
    // New velocities of kept particles (the momentum of thermalize_at_birth), by storage index.
    let mut kicks: BTreeMap<usize, [f64; 3]> = BTreeMap::new();
    for &(i, f) in &splits {
        let parts = f.split as usize;
        let h = ps.h[i];
        let h_d = h / f64::from(f.split).cbrt();
        let u = coarse_coordinate(f, ps.pos[i][f.axis], sim_box);
        let dir = if f.fine_below { 1.0 } else { -1.0 };
        let limit = 0.5 * f.widths[1] - u;
        let radius = ball(i, f);
        let tries = tries_of(f);
        // Candidate k: the draws k·n … k·n + n − 1 of the parent's stream (k = 0 is the paper's
        // single draw).
        let candidates: Vec<(Vec<[f64; 3]>, bool)> = (0..tries)
            .map(|k| {
                let mut dr = split_displacements(&stream, ps.tag[i], parts, radius, k * f.split);
                // Keep the daughters out of the coarsening zone: u + s·Δu_k ≤ w_o/2 for all k.
                let worst = dr.iter().map(|d| dir * d[f.axis]).fold(f64::MIN, f64::max);
                let clip = worst > limit;
                if clip {
                    let s = (limit / worst).max(0.0) * (1.0 - 1e-9);
                    for d in &mut dr {
                        d[f.axis] *= s;
                    }
                }
                (dr, clip)
            })
            .collect();
        let extra = 2 * tries * f.split;
        // ΔU of every candidate (the paper's single one too: it is reported).
        let near = locality
            .as_ref()
            .map(|loc| loc.within(ps, sim_box, ps.pos[i], reach(radius)));
        let (du, h_new): (Vec<f64>, Vec<Vec<f64>>) = candidates
            .iter()
            .map(|(dr, _)| {
                let mut added: Vec<Added> = dr
                    .iter()
                    .map(|d| Added {
                        pos: std::array::from_fn(|a| ps.pos[i][a] + d[a]),
                        mass: f.fine_mass,
                        h: h_d,
                    })
                    .collect();
                let Some(near) = near.as_ref() else {
                    return (0.0, vec![h_d; parts]);
                };
                if let Some(h0) = ctx.variable_h0 {
                    let gone = |k: usize| k == i || used[k];
                    let others = placed_near(&placed, ps.pos[i]);
                    let around = Surroundings {
                        near,
                        gone: &gone,
                        placed: &others,
                    };
                    settled_h(&energy, around, &mut added, h0, h_range);
                }
                (
                    delta_u(&energy, near, &[i], &added),
                    added.iter().map(|a| a.h).collect(),
                )
            })
            .unzip();
        let pick = if du.len() > 1 {
            let u = unit(stream.particle_words(ps.tag[i], extra)[0]);
            boltzmann_choice(&du, ctx.temperature, u)
        } else {
            0
        };
        report.energy += du[pick];
        let (dr, clip) = &candidates[pick];
        report.clipped += u64::from(*clip);
        let mut vel = vec![kicks.get(&i).copied().unwrap_or(ps.vel[i]); parts];
        if f.placement == SplitPlacement::Boltzmann && ctx.temperature > 0.0 {
            // The new relative velocities from the Maxwell distribution (Σ δ = 0: momentum kept).
            let sd = (ctx.temperature / f.fine_mass).sqrt();
            let d: Vec<[f64; 3]> = (0..f.split)
                .map(|k| {
                    let g = normals4(stream.particle_words(ps.tag[i], extra + 1 + k));
                    [g[0] * sd, g[1] * sd, g[2] * sd]
                })
                .collect();
            let mean: [f64; 3] =
                std::array::from_fn(|a| d.iter().map(|x| x[a]).sum::<f64>() / parts as f64);
            for (v, dk) in vel.iter_mut().zip(&d) {
                for a in 0..3 {
                    v[a] += dk[a] - mean[a];
                }
            }
            if let Some(near) = near.as_ref() {
                let g = normals4(stream.particle_words(ps.tag[i], extra + 1 + f.split));
                let gone = |k: usize| k == i || used[k];
                let local = Local {
                    ps,
                    sim_box,
                    near,
                    gone: &gone,
                    center: ps.pos[i],
                    radius: ctx.kernel.support(h),
                };
                thermalize_at_birth(
                    &local,
                    f.fine_mass,
                    &mut vel,
                    ctx.temperature,
                    g,
                    &mut kicks,
                );
            }
        }
        for ((d, v), &h_d) in dr.iter().zip(vel).zip(&h_new[pick]) {
            let pos = std::array::from_fn(|a| ps.pos[i][a] + d[a]);
            if let Some(p) = placed.as_mut() {
                p.push(sim_box.wrap(pos));
            }
            changes.add.push((
                NewParticle {
                    kind: Kind::Fluid,
                    pos: sim_box.wrap(pos),
                    vel: v,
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
    let inc = &ctx.pairs.incidence;
    for &(i, f) in &merges {
        if used[i] {
            continue;
        }
        let support = ctx.kernel.support(ps.h[i]);
        // Unpaired fine neighbours within the support, nearest first (ties by tag).
        let mut cand: Vec<(f64, u64, usize, [f64; 3])> = inc
            .of(i)
            .iter()
            .filter_map(|&e| {
                let p = (e >> 1) as usize;
                let j = if e & 1 == 0 {
                    ctx.pairs.j[p] as usize
                } else {
                    ctx.pairs.i[p] as usize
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
        let mut h = 0.0;
        for &(j, d) in &members {
            let w = ps.mass[j] / m_tot;
            for a in 0..3 {
                shift[a] += w * d[a];
            }
            h += w * ps.h[j];
        }
        let com: [f64; 3] = std::array::from_fn(|a| ps.pos[i][a] + shift[a]);
        let h_com = (h * f64::from(f.split).cbrt()).min(h_range.1);
        let removed: Vec<usize> = members.iter().map(|&(j, _)| j).collect();
        // Candidate 0 is the centre of mass (Eq. (33)); a Boltzmann placement adds K − 1 points
        // in the ball of radius MERGE_BALL·h_i around it and takes one ∝ exp(−ΔU/k_BT).
        let tries = tries_of(f);
        let mstream = Stream::new(ctx.seed, Purpose::Merge, ctx.step);
        let spots: Vec<[f64; 3]> = (0..tries)
            .map(|k| {
                if k == 0 {
                    return com;
                }
                let d = split_displacements(&mstream, ps.tag[i], 2, MERGE_BALL * ps.h[i], k)[0];
                std::array::from_fn(|a| com[a] + d[a])
            })
            .collect();
        // |member − centre of mass| ≤ 2 × support (every member is within the support of i).
        let spread = members
            .iter()
            .map(|&(_, d)| distance3(d, shift))
            .fold(0.0, f64::max);
        let near = locality
            .as_ref()
            .map(|loc| loc.within(ps, sim_box, com, merge_reach(spread)));
        let trials: Vec<(f64, f64)> = spots
            .iter()
            .map(|&pos| {
                let mut added = [Added {
                    pos,
                    mass: m_tot,
                    h: h_com,
                }];
                let Some(near) = near.as_ref() else {
                    return (0.0, h_com);
                };
                if let Some(h0) = ctx.variable_h0 {
                    let gone = |k: usize| used[k] || removed.contains(&k);
                    let others = placed_near(&placed, com);
                    let around = Surroundings {
                        near,
                        gone: &gone,
                        placed: &others,
                    };
                    settled_h(&energy, around, &mut added, h0, h_range);
                }
                (delta_u(&energy, near, &removed, &added), added[0].h)
            })
            .collect();
        let pick = if tries > 1 {
            let du: Vec<f64> = trials.iter().map(|t| t.0).collect();
            let u = unit(mstream.particle_words(ps.tag[i], 2 * tries + 1)[0]);
            boltzmann_choice(&du, ctx.temperature, u)
        } else {
            0
        };
        report.merge_energy += trials[pick].0;
        let (pos, h) = (spots[pick], trials[pick].1);
        let mut vel = [0.0; 3];
        let mut phi = 0.0;
        for &(j, _) in &members {
            let vj = kicks.get(&j).copied().unwrap_or(ps.vel[j]);
            for (v, vj) in vel.iter_mut().zip(vj) {
                *v += ps.mass[j] * vj;
            }
            phi += ps.mass[j] * ps.phi[j];
        }
        let mut vel = [vel.map(|p| p / m_tot)];
        if let (SplitPlacement::Boltzmann, true, Some(near)) =
            (f.placement, ctx.temperature > 0.0, near.as_ref())
        {
            let g = normals4(mstream.particle_words(ps.tag[i], 2 * tries + 2));
            let gone = |k: usize| used[k] || removed.contains(&k);
            let local = Local {
                ps,
                sim_box,
                near,
                gone: &gone,
                center: pos,
                radius: ctx.kernel.support(h),
            };
            thermalize_at_birth(&local, m_tot, &mut vel, ctx.temperature, g, &mut kicks);
        }
        let [vel] = vel;
        let weights: Vec<(usize, f64)> = members
            .iter()
            .map(|&(j, _)| (j, ps.mass[j] / m_tot))
            .collect();
        for &(j, _) in &members {
            used[j] = true;
            changes.remove.push(j);
        }
        if let Some(p) = placed.as_mut() {
            p.push(sim_box.wrap(pos));
        }
        changes.add.push((
            NewParticle {
                kind: Kind::Fluid,
                pos: sim_box.wrap(pos),
                vel,
                mass: m_tot,
                phi: phi / m_tot,
                h,
                group: ps.group[i],
            },
            weights,
        ));
        report.merges += 1;
    }
    // With several events close together (a start-up, a zone swept at once) each settled h above
    // saw the state before the later ones: settle all new particles again, together.
    if let (Some(h0), Some(loc)) = (ctx.variable_h0, locality.as_ref())
        && changes.add.len() > 1
    {
        let gone = |j: usize| used[j];
        for _ in 0..2 {
            settle_together(&mut changes.add, &energy, loc, &gone, wide, h0, h_range);
        }
    }
    changes.velocities = kicks.into_iter().filter(|&(k, _)| !used[k]).collect();
    changes.remove.sort_unstable();
    (changes, report)
}

/// The positions placed so far by a pass in the cells around `c` (none without a locality).
fn placed_near(placed: &Option<Placed<'_>>, c: [f64; 3]) -> Vec<[f64; 3]> {
    placed
        .as_ref()
        .map(|p| p.positions_around(c))
        .unwrap_or_default()
}

/// One Jacobi sweep of [`settled_h`] over all particles a pass adds, each against the final
/// particle set (`gone`: removed by the pass; the other new particles present).
fn settle_together(
    add: &mut [(NewParticle, Vec<(usize, f64)>)],
    energy: &EnergyContext<'_>,
    loc: &Locality,
    gone: &dyn Fn(usize) -> bool,
    reach: f64,
    h0: f64,
    h_range: (f64, f64),
) {
    let mut all = Placed::new(loc, energy.sim_box);
    for (p, _) in add.iter() {
        all.push(p.pos);
    }
    let settled: Vec<f64> = (0..add.len())
        .map(|k| {
            let p = &add[k].0;
            let near = loc.within(energy.particles, energy.sim_box, p.pos, reach);
            let others: Vec<[f64; 3]> = all
                .around(p.pos)
                .into_iter()
                .filter(|&q| q != k)
                .map(|q| add[q].0.pos)
                .collect();
            let mut one = [Added {
                pos: p.pos,
                mass: p.mass,
                h: p.h,
            }];
            let around = Surroundings {
                near: &near,
                gone,
                placed: &others,
            };
            settled_h(energy, around, &mut one, h0, h_range);
            one[0].h
        })
        .collect();
    for ((p, _), h) in add.iter_mut().zip(settled) {
        p.h = h;
    }
}

/// The kept particles around an event.
struct Local<'a> {
    ps: &'a Particles,
    sim_box: &'a SimBox,
    /// Candidates (every particle within `radius` of `center` among them).
    near: &'a [usize],
    /// Removed by this event or an earlier one of the pass.
    gone: &'a dyn Fn(usize) -> bool,
    center: [f64; 3],
    radius: f64,
}

/// Give the particles one event creates (`vel`, each of mass `m_each`) a centre-of-mass velocity
/// drawn afresh from the Maxwell distribution about the local flow, and the momentum that takes
/// to the kept fluid particles within `radius` (a common shift ∝ 1, so momentum is exact;
/// `kicks` holds their new velocities). The new particles' relative velocities are kept.
///
/// Why (MODEL §8 [choice], docs/validation.md): an event fires when a particle crosses into a
/// zone, and particles crossing a plane carry the flux-weighted distribution, ⟨m v_n²⟩ = 2k_BT
/// along the normal. A merged particle inherits that through its momentum, daughters through
/// their parent's: measured at birth T = 1.17 (merged, n = 2) to 1.28, relaxing over 1–5 time
/// units, so the zones where particles are born run hot.
fn thermalize_at_birth(
    local: &Local<'_>,
    m_each: f64,
    vel: &mut [[f64; 3]],
    temperature: f64,
    g: [f64; 4],
    kicks: &mut BTreeMap<usize, [f64; 3]>,
) {
    let ps = local.ps;
    let v_of = |k: usize| kicks.get(&k).copied().unwrap_or(ps.vel[k]);
    let group: Vec<usize> = local
        .near
        .iter()
        .copied()
        .filter(|&k| {
            !(local.gone)(k)
                && ps.kind[k] == Kind::Fluid
                && energy::distance(local.sim_box, ps.pos[k], local.center) < local.radius
        })
        .collect();
    if group.is_empty() {
        return;
    }
    let m_new = m_each * vel.len() as f64;
    let m_group: f64 = group.iter().map(|&k| ps.mass[k]).sum();
    let mut p_new = [0.0; 3];
    let mut p_group = [0.0; 3];
    for v in vel.iter() {
        for a in 0..3 {
            p_new[a] += m_each * v[a];
        }
    }
    for &k in &group {
        let v = v_of(k);
        for a in 0..3 {
            p_group[a] += ps.mass[k] * v[a];
        }
    }
    let sd = (temperature / m_new).sqrt();
    let flow: [f64; 3] = std::array::from_fn(|a| (p_new[a] + p_group[a]) / (m_new + m_group));
    let v_com: [f64; 3] = std::array::from_fn(|a| p_new[a] / m_new);
    let dv: [f64; 3] = std::array::from_fn(|a| flow[a] + sd * g[a] - v_com[a]);
    for v in vel.iter_mut() {
        for a in 0..3 {
            v[a] += dv[a];
        }
    }
    let shift: [f64; 3] = std::array::from_fn(|a| -m_new * dv[a] / m_group);
    let new: Vec<(usize, [f64; 3])> = group
        .iter()
        .map(|&k| {
            let v = v_of(k);
            (k, std::array::from_fn(|a| v[a] + shift[a]))
        })
        .collect();
    kicks.extend(new);
}

/// Candidates weighed per split or merge: 1 for the paper's rule, `candidates` for the
/// Boltzmann placement.
fn tries_of(f: &InterfaceSpec) -> u32 {
    match f.placement {
        SplitPlacement::Paper => 1,
        SplitPlacement::Boltzmann => f.candidates.max(1),
    }
}

/// |a − b|.
fn distance3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Radius of the ball of [`SplitPlacement::Boltzmann`] candidates, in units of the parent's h
/// (MODEL §8 [choice]; measured in docs/validation.md).
pub const BOLTZMANN_BALL: f64 = 0.5;

/// Radius of the ball around the centre of mass where [`SplitPlacement::Boltzmann`] merge
/// candidates lie, in units of the merge candidate's h (MODEL §8 [choice]).
pub const MERGE_BALL: f64 = 0.25;

/// Index of the candidate chosen with probability ∝ exp(−ΔU_k/k_BT) by the uniform `u` ∈ (0, 1)
/// (the lowest ΔU at k_BT = 0).
fn boltzmann_choice(du: &[f64], temperature: f64, u: f64) -> usize {
    let lowest = du
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(k, _)| k);
    if temperature <= 0.0 {
        return lowest;
    }
    let w: Vec<f64> = du
        .iter()
        .map(|&x| (-(x - du[lowest]) / temperature).exp())
        .collect();
    let total: f64 = w.iter().sum();
    let mut acc = 0.0;
    for (k, &wk) in w.iter().enumerate() {
        acc += wk / total;
        if u < acc {
            return k;
        }
    }
    lowest
}

/// Eq. (32): n displacements of a split of the particle `tag`, uniform in the ball of radius `h`;
/// for n = 2 the pair ±Δr, for n > 2 n draws minus their mean (Σ Δr_k = 0). `first` is the index
/// of the first draw of the parent's stream to use (candidate sets use consecutive blocks).
fn split_displacements(stream: &Stream, tag: u64, n: usize, h: f64, first: u32) -> Vec<[f64; 3]> {
    let draw = |k: u32| -> [f64; 3] {
        let g = normals4(stream.particle_words(tag, 2 * k));
        let w = stream.particle_words(tag, 2 * k + 1);
        let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt().max(1e-300);
        let r = h * unit(w[0]).cbrt();
        [r * g[0] / norm, r * g[1] / norm, r * g[2] / norm]
    };
    if n == 2 {
        let d = draw(first);
        return vec![d, d.map(|x| -x)];
    }
    let mut ds: Vec<[f64; 3]> = (0..n as u32).map(|k| draw(first + k)).collect();
    let mean: [f64; 3] = std::array::from_fn(|a| ds.iter().map(|d| d[a]).sum::<f64>() / n as f64);
    for d in &mut ds {
        for a in 0..3 {
            d[a] -= mean[a];
        }
    }
    ds
}

/// Apply `changes` to the particle store (every field: removals through the store's one field
/// list; a new particle's acceleration and solute rate are its sources' combined with the weights
/// of [`Changes::add`]). Kept particles keep their relative storage order; new ones are appended
/// in plan order, with fresh tags.
pub fn apply_changes(particles: &mut Particles, changes: &Changes) {
    let n = particles.len();
    // The new particles' accelerations and solute rates (the integrator's memory, MODEL §7):
    // the weighted sums of their sources', computed before anything moves.
    let (acc, rate) = (&particles.acc, &particles.rate);
    let new_acc: Vec<[f64; 3]> = changes
        .add
        .iter()
        .map(|(_, w)| {
            let mut s = [0.0; 3];
            for &(j, x) in w {
                for a in 0..3 {
                    s[a] += x * acc[j][a];
                }
            }
            s
        })
        .collect();
    let new_rate: Vec<f64> = changes
        .add
        .iter()
        .map(|(_, w)| w.iter().map(|&(j, x)| x * rate[j]).sum())
        .collect();
    for &(i, v) in &changes.velocities {
        particles.vel[i] = v;
    }
    let mut keep = vec![true; n];
    for &i in &changes.remove {
        keep[i] = false;
    }
    particles.retain_mask(&keep);
    let first = particles.len();
    for (p, _) in &changes.add {
        particles.push(*p);
    }
    particles.acc[first..].copy_from_slice(&new_acc);
    particles.rate[first..].copy_from_slice(&new_rate);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iface() -> InterfaceSpec {
        InterfaceSpec::paper(2, 50.0, true, 100.0)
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

    /// The choice frequencies are the Boltzmann weights e^{−ΔU/k_BT}/Z: over 60 000 evenly spaced
    /// u ∈ (0, 1) each frequency is its weight to within 1/60 000 (the test allows 0.01).
    #[test]
    fn boltzmann_choice_follows_the_boltzmann_weights() {
        let du = [3.0, 0.0, 1.0, 10.0];
        let z: f64 = du.iter().map(|&x: &f64| (-x / 2.0).exp()).sum();
        let draws = 60_000;
        let mut hits = [0usize; 4];
        for k in 0..draws {
            hits[boltzmann_choice(&du, 2.0, (k as f64 + 0.5) / draws as f64)] += 1;
        }
        for (k, &h) in hits.iter().enumerate() {
            let want = (-du[k] / 2.0).exp() / z;
            let got = h as f64 / draws as f64;
            assert!((got - want).abs() < 0.01, "candidate {k}: {got} vs {want}");
        }
        assert_eq!(boltzmann_choice(&du, 0.0, 0.9), 1);
    }

    #[test]
    fn split_displacements_sum_to_zero_and_stay_in_the_ball() {
        let s = Stream::new(3, Purpose::Split, 9);
        for n in [2, 3, 4] {
            let d = split_displacements(&s, 17, n, 7.5, 0);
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
            split_displacements(&s, 17, 2, 7.5, 0),
            split_displacements(&s, 17, 2, 7.5, 0)
        );
    }
}
