//! Time integrators: [`groot_warren::GrootWarren`] for the moving particles (MODEL §7) and
//! [`SoluteEulerMaruyama`] for the solute.
//!
//! For fixed particles (paper Sec. IV case 1) the solute equation is advanced by Euler–Maruyama
//! (MODEL §7). When a step would take some φ outside [0, 1] the step is redone with sub-steps whose
//! noise is a Brownian-bridge refinement of the same Wiener increments (MODEL §4.5, after
//! Sotiropoulos & Kaznessis 2008), so the driving Brownian path — and with it the statistics — is
//! unchanged; only the discretisation is refined where it failed.

pub mod groot_warren;

use crate::diffusion::{
    Increments, SolutePairs, chemical_potentials, draw_increments, pair_fluxes,
};
use crate::neighbour::PairList;
use crate::noise::{Purpose, Stream};
use crate::particles::{Kind, Particles, Tag};
use crate::spec::{BoundsPolicy, Scheme, SoluteParams};
use crate::sweep::net_flux;
use crate::walls::PairBoundary;
use rayon::prelude::*;

/// What happened during one solute step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SoluteStepReport {
    /// Particles whose plain Euler–Maruyama update left [0, 1] (each counted once per failed trial).
    pub excursions: u64,
    /// Brownian-bridge bisections performed.
    pub refinements: u64,
    /// Solute that entered the fluid through the walls during the step (MODEL §6).
    pub wall_solute: f64,
}

/// A number in a message: as is between 10⁻⁴ and 10⁶ in magnitude (and 0), else in scientific
/// notation to four digits (a run that blew up reports 1.231e143, not 144 digits).
#[derive(Debug, Clone, Copy)]
pub struct Readable(pub f64);

impl std::fmt::Display for Readable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-4..1e6).contains(&a) {
            match f.precision() {
                Some(p) => write!(f, "{:.*}", p, self.0),
                None => write!(f, "{}", self.0),
            }
        } else {
            write!(f, "{:.3e}", self.0)
        }
    }
}

/// Why a step could not be completed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// φ would leave [0, 1] and the bounds policy could not avoid it.
    #[error(
        "step {step}: solute mass fraction of particle {tag} would become {} (outside [0, 1]) {why}",
        Readable(*phi)
    )]
    PhiOutOfBounds {
        /// Step number.
        step: u64,
        /// Tag of the first offending particle.
        tag: Tag,
        /// The value it would take.
        phi: f64,
        /// Which policy gave up.
        why: &'static str,
    },
    /// The dynamics became unstable.
    #[error("step {step}: particle {tag} {what}")]
    Unstable {
        /// Step number.
        step: u64,
        /// Tag of the offending particle.
        tag: Tag,
        /// What happened and what to do.
        what: String,
    },
    /// A non-finite value appeared.
    #[error("step {step}: {quantity} of particle {tag} is not finite ({value})")]
    NonFinite {
        /// Step number.
        step: u64,
        /// Tag of the first offending particle.
        tag: Tag,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// A decomposed run: the failure another rank found (its message), so that every rank stops
    /// with the same one.
    #[error("{message}")]
    Elsewhere {
        /// Step number.
        step: u64,
        /// Tag of the offending particle.
        tag: Tag,
        /// The failing rank's message.
        message: String,
    },
}

impl StepError {
    /// The tag of the particle the error is about.
    pub fn tag(&self) -> Tag {
        match *self {
            StepError::PhiOutOfBounds { tag, .. }
            | StepError::Unstable { tag, .. }
            | StepError::NonFinite { tag, .. }
            | StepError::Elsewhere { tag, .. } => tag,
        }
    }

    /// The step the error happened at.
    pub fn step(&self) -> u64 {
        match *self {
            StepError::PhiOutOfBounds { step, .. }
            | StepError::Unstable { step, .. }
            | StepError::NonFinite { step, .. }
            | StepError::Elsewhere { step, .. } => step,
        }
    }
}

/// Euler–Maruyama for the solute on fixed particles, with Brownian-bridge sub-stepping.
#[derive(Debug, Default)]
pub struct SoluteEulerMaruyama {
    flux: Vec<f64>,
    mu: Vec<f64>,
    trial: Vec<f64>,
}

/// Inputs of one solute step that do not change during it.
pub struct SoluteStep<'a> {
    /// Model parameters.
    pub params: &'a SoluteParams,
    /// Pair list.
    pub pairs: &'a PairList,
    /// Pair constants.
    pub sp: &'a SolutePairs,
    /// Wall factors per pair (`None` without walls).
    pub boundary: Option<&'a PairBoundary>,
    /// Run seed.
    pub seed: u64,
    /// Step number (keys the noise).
    pub step: u64,
    /// The other ranks of a decomposed run: the excursion count and the first offender are
    /// global, and the ghosts' φ is refreshed between Brownian-bridge sub-steps.
    pub comm: &'a dyn crate::comm::Comm,
    /// The particles below this index are this rank's own (checked for excursions); the rest
    /// are ghosts.
    pub owned: usize,
}

impl SoluteEulerMaruyama {
    /// Advance φ of all fluid particles by `dt`.
    pub fn step(
        &mut self,
        s: &SoluteStep<'_>,
        particles: &mut Particles,
        dt: f64,
    ) -> Result<SoluteStepReport, StepError> {
        let np = s.pairs.len();
        self.flux.resize(np, 0.0);
        self.mu.resize(particles.len(), 0.0);
        self.trial.resize(particles.len(), 0.0);
        let stream = Stream::new(s.seed, Purpose::Solute, s.step);
        let mut report = SoluteStepReport::default();
        let fast = Increments::Draw {
            stream,
            sqrt_dt: dt.sqrt(),
        };
        if self.trial_update(s, particles, dt, fast).is_none() {
            std::mem::swap(&mut particles.phi, &mut self.trial);
            report.wall_solute = self.wall_influx(s);
            return Ok(report);
        }
        // Rare path: materialise the increments (the same numbers) and refine.
        let mut w = vec![0.0; np];
        draw_increments(&stream, s.sp, dt.sqrt(), &mut w);
        self.advance(s, particles, dt, &w, 0, 1, &mut report)?;
        Ok(report)
    }

    /// Try one Euler–Maruyama step of length `dt` with increments `w`; on an excursion, bisect
    /// the interval with a Brownian bridge (node numbering: root 1, children 2k and 2k+1).
    #[allow(clippy::too_many_arguments)]
    fn advance(
        &mut self,
        s: &SoluteStep<'_>,
        particles: &mut Particles,
        dt: f64,
        w: &[f64],
        depth: u32,
        node: u64,
        report: &mut SoluteStepReport,
    ) -> Result<(), StepError> {
        let out = self.trial_update(s, particles, dt, Increments::Given(w));
        if let Some((first, count)) = out {
            // The offender with the smallest tag, over all ranks; its owner tells its value.
            let tag = s.comm.min_u64(first.map_or(u64::MAX, |i| particles.tag[i]));
            let mine = first.filter(|&i| particles.tag[i] == tag);
            let phi = f64::from_bits(
                s.comm
                    .min_u64(mine.map_or(u64::MAX, |i| self.trial[i].to_bits())),
            );
            if !phi.is_finite() {
                return Err(StepError::NonFinite {
                    step: s.step,
                    tag,
                    quantity: "solute mass fraction",
                    value: phi,
                });
            }
            report.excursions += count;
            let max_depth = match s.params.bounds {
                BoundsPolicy::Stop => {
                    return Err(StepError::PhiOutOfBounds {
                        step: s.step,
                        tag,
                        phi,
                        why: "and concentration.bounds = \"stop\"",
                    });
                }
                BoundsPolicy::Substep { max_depth } => max_depth,
            };
            if depth >= max_depth {
                return Err(StepError::PhiOutOfBounds {
                    step: s.step,
                    tag,
                    phi,
                    why: "even after the maximum number of Brownian-bridge sub-steps (concentration.max_substep_depth); reduce run.dt",
                });
            }
            report.refinements += 1;
            // Brownian bridge: W(dt/2) | W(dt) = w  ~  N(w/2, dt/4).
            let stream = Stream::new(s.seed, Purpose::SoluteBridge, s.step).substream(node);
            let mut first_half = vec![0.0; w.len()];
            draw_increments(&stream, s.sp, 0.5 * dt.sqrt(), &mut first_half);
            first_half
                .iter_mut()
                .zip(w)
                .for_each(|(m, &wt)| *m += 0.5 * wt);
            let second_half: Vec<f64> = w.iter().zip(&first_half).map(|(a, b)| a - b).collect();
            self.advance(
                s,
                particles,
                0.5 * dt,
                &first_half,
                depth + 1,
                2 * node,
                report,
            )?;
            self.advance(
                s,
                particles,
                0.5 * dt,
                &second_half,
                depth + 1,
                2 * node + 1,
                report,
            )?;
            return Ok(());
        }
        std::mem::swap(&mut particles.phi, &mut self.trial);
        report.wall_solute += self.wall_influx(s);
        // The next sub-step reads the ghosts' φ: their owners' (no-op in one process).
        s.comm.halo(crate::comm::Halo::Solute, particles);
        Ok(())
    }

    /// Solute into the fluid through the walls in the last accepted trial.
    fn wall_influx(&self, s: &SoluteStep<'_>) -> f64 {
        s.boundary
            .map_or(0.0, |b| b.wall_influx(&self.flux, s.comm))
    }

    /// Compute φ + Δφ into `self.trial`; if some owned particle of any rank is outside [0, 1]
    /// (or non-finite): this rank's offender with the smallest tag (if it has one) and the
    /// number of offenders over all ranks.
    fn trial_update(
        &mut self,
        s: &SoluteStep<'_>,
        particles: &Particles,
        dt: f64,
        w: Increments<'_>,
    ) -> Option<(Option<usize>, u64)> {
        if s.params.scheme == Scheme::Generic {
            chemical_potentials(s.params, &particles.phi, &particles.mass, &mut self.mu);
        }
        pair_fluxes(
            s.params,
            s.pairs,
            s.sp,
            s.boundary,
            &particles.phi,
            &particles.mass,
            &self.mu,
            w,
            dt,
            &mut self.flux,
        );
        // Reduce the pair fluxes onto particles and update, in one pass (fixed summation order).
        let (phi, mass, kind) = (&particles.phi, &particles.mass, &particles.kind);
        let (inc, flux) = (&s.pairs.incidence, &self.flux);
        self.trial
            .par_iter_mut()
            .with_min_len(256)
            .enumerate()
            .for_each(|(i, t)| {
                *t = if kind[i] == Kind::Fluid {
                    phi[i] + net_flux(inc.of(i), flux) / mass[i]
                } else {
                    phi[i]
                };
            });
        let mut first: Option<usize> = None;
        let mut count = 0u64;
        for (i, &t) in self.trial[..s.owned].iter().enumerate() {
            if !(0.0..=1.0).contains(&t) {
                count += 1;
                if first.is_none_or(|f| particles.tag[i] < particles.tag[f]) {
                    first = Some(i);
                }
            }
        }
        let count = s.comm.sum_u64(count);
        (count > 0).then_some((first, count))
    }
}

#[cfg(test)]
mod tests {
    use super::Readable;

    #[test]
    fn messages_show_huge_and_tiny_numbers_in_scientific_notation() {
        assert_eq!(format!("{}", Readable(1.231_124_7e143)), "1.231e143");
        assert_eq!(format!("{}", Readable(-2.5e-9)), "-2.500e-9");
        assert_eq!(format!("{:.3}", Readable(7.8351)), "7.835");
        assert_eq!(format!("{}", Readable(1.5)), "1.5");
        assert_eq!(format!("{}", Readable(0.0)), "0");
        assert_eq!(format!("{}", Readable(f64::NAN)), "NaN");
    }
}
