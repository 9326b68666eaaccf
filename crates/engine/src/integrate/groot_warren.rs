//! The Groot–Warren modified velocity-Verlet integrator of the moving particles (MODEL §7):
//!
//! - drift: r ← r + Δt v + ½Δt² a, ṽ = v + λΔt a (and φ̃ = φ + λΔt R);
//! - forces a′ (and rates R′) at the new positions with ṽ (φ̃);
//! - kick: v ← v + ½Δt (a + a′) (and φ ← φ + ½Δt (R + R′) with `solute_integrator = "groot_warren"`).
//!
//! λ = ½ is plain velocity-Verlet; Groot & Warren (1997) recommend λ = 0.65 for DPD. Wall
//! particles do not move: their ṽ and φ̃ are their v and φ. Both halves work on fixed chunks of
//! particles (each writing only its own), so the bits do not depend on the thread count.

use crate::particles::Kind;
use crate::sweep::PARTICLE_CHUNK;
use rayon::prelude::*;

/// Groot–Warren velocity-Verlet with step `dt` and prediction factor `lambda` (MODEL §7). (The
/// default, Δt = 0, is a placeholder until the spec's values are set.)
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GrootWarren {
    /// Δt.
    pub dt: f64,
    /// λ of the velocity prediction.
    pub lambda: f64,
}

/// What the drift reads and writes, per particle.
pub struct Drift<'a> {
    /// Fluid or wall.
    pub kind: &'a [Kind],
    /// Positions (advanced).
    pub pos: &'a mut [[f64; 3]],
    /// Velocities v.
    pub vel: &'a [[f64; 3]],
    /// Mass fractions φ.
    pub phi: &'a [f64],
    /// Accelerations a of the last force evaluation.
    pub acc: &'a [[f64; 3]],
    /// Solute rates R of the last evaluation.
    pub rate: &'a [f64],
    /// Predicted velocities ṽ (written).
    pub vel_pred: &'a mut [[f64; 3]],
    /// Predicted mass fractions φ̃ (written).
    pub phi_pred: &'a mut [f64],
    /// Only particles below this index are checked against the displacement limit (a rank's
    /// owned particles; its ghosts move as their owners say).
    pub checked: usize,
}

/// What the kick reads and writes, per particle.
pub struct Kick<'a> {
    /// Fluid or wall.
    pub kind: &'a [Kind],
    /// Velocities (corrected).
    pub vel: &'a mut [[f64; 3]],
    /// Mass fractions (corrected when `solute` is set).
    pub phi: &'a mut [f64],
    /// Accelerations a of the evaluation before the drift.
    pub acc_old: &'a [[f64; 3]],
    /// Accelerations a′ at the new positions.
    pub acc_new: &'a [[f64; 3]],
    /// Solute rates R before the drift.
    pub rate_old: &'a [f64],
    /// Solute rates R′ at the new positions.
    pub rate_new: &'a [f64],
    /// Whether φ is integrated here too (`solute_integrator = "groot_warren"`).
    pub solute: bool,
}

impl GrootWarren {
    /// The drift half of MODEL §7 on every fluid particle. Returns the first particle (in index
    /// order, so the same for any thread count) whose displacement exceeds `limit`, with the
    /// displacement.
    pub fn drift(&self, s: Drift<'_>, limit: f64) -> Option<(usize, f64)> {
        let dt = self.dt;
        let limit2 = limit * limit;
        let Drift {
            kind,
            pos,
            vel,
            phi,
            acc,
            rate,
            vel_pred,
            phi_pred,
            checked,
        } = s;
        pos.par_chunks_mut(PARTICLE_CHUNK)
            .zip(vel_pred.par_chunks_mut(PARTICLE_CHUNK))
            .zip(phi_pred.par_chunks_mut(PARTICLE_CHUNK))
            .enumerate()
            .map(|(c, ((pos, vel_pred), phi_pred))| {
                let mut first = None;
                for (k, r) in pos.iter_mut().enumerate() {
                    let i = c * PARTICLE_CHUNK + k;
                    (vel_pred[k], phi_pred[k]) =
                        self.predicted(kind[i], vel[i], acc[i], phi[i], rate[i]);
                    if kind[i] != Kind::Fluid {
                        continue;
                    }
                    let (v, a) = (vel[i], acc[i]);
                    let mut d2 = 0.0;
                    for x in 0..3 {
                        let d = dt * v[x] + 0.5 * dt * dt * a[x];
                        r[x] += d;
                        d2 += d * d;
                    }
                    if d2 > limit2 && i < checked && first.is_none() {
                        first = Some((i, d2.sqrt()));
                    }
                }
                first
            })
            .reduce(|| None, |a, b| a.or(b))
    }

    /// The drift's predictions of one particle: ṽ = v + λΔt a and φ̃ = φ + λΔt R for a fluid
    /// particle, v and φ for a wall particle.
    #[inline(always)]
    fn predicted(
        &self,
        kind: Kind,
        v: [f64; 3],
        a: [f64; 3],
        phi: f64,
        rate: f64,
    ) -> ([f64; 3], f64) {
        if kind != Kind::Fluid {
            return (v, phi);
        }
        let (dt, lambda) = (self.dt, self.lambda);
        (
            std::array::from_fn(|x| v[x] + lambda * dt * a[x]),
            phi + lambda * dt * rate,
        )
    }

    /// The kick half of MODEL §7 on every fluid particle. `sane(v, φ, i)` checks a particle
    /// after its update; returns whether some particle failed it (the caller then names it).
    pub fn kick(&self, s: Kick<'_>, sane: impl Fn(&[f64; 3], f64, usize) -> bool + Sync) -> bool {
        let dt = self.dt;
        let Kick {
            kind,
            vel,
            phi,
            acc_old,
            acc_new,
            rate_old,
            rate_new,
            solute,
        } = s;
        vel.par_chunks_mut(PARTICLE_CHUNK)
            .zip(phi.par_chunks_mut(PARTICLE_CHUNK))
            .enumerate()
            .map(|(c, (vel, phi))| {
                let mut suspect = false;
                for (k, v) in vel.iter_mut().enumerate() {
                    let i = c * PARTICLE_CHUNK + k;
                    if kind[i] != Kind::Fluid {
                        continue;
                    }
                    let (a0, a1) = (acc_old[i], acc_new[i]);
                    for x in 0..3 {
                        v[x] += 0.5 * dt * (a0[x] + a1[x]);
                    }
                    if solute {
                        phi[k] += 0.5 * dt * (rate_old[i] + rate_new[i]);
                    }
                    suspect |= !sane(v, phi[k], i);
                }
                suspect
            })
            .reduce(|| false, |a, b| a | b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::{Purpose, Stream, normals4};
    use crate::stats::monotone_sequence_stderr;

    /// One step of `n` independent Ornstein–Uhlenbeck modes dφ = −kφ dt + σ dW (σ² = 2k: the
    /// stationary variance 1) through the engine's drift and kick, the rate R′ = −kφ̃ + σξ/√Δt
    /// evaluated at the prediction as the solute pass does (noise as increment / Δt).
    fn ou_step(gw: &GrootWarren, k: f64, step: u64, phi: &mut [f64], rate: &mut Vec<f64>) {
        let n = phi.len();
        let kind = vec![Kind::Fluid; n];
        let (mut pos, vel, acc) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        let (mut vel_pred, mut phi_pred) = (vec![[0.0; 3]; n], vec![0.0; n]);
        let drift = Drift {
            kind: &kind,
            pos: &mut pos,
            vel: &vel,
            phi,
            acc: &acc,
            rate,
            vel_pred: &mut vel_pred,
            phi_pred: &mut phi_pred,
            checked: n,
        };
        assert!(gw.drift(drift, f64::INFINITY).is_none());
        let stream = Stream::new(7, Purpose::Solute, step);
        let s = (2.0 * k / gw.dt).sqrt();
        let rate_new: Vec<f64> = (0..n)
            .map(|i| -k * phi_pred[i] + s * normals4(stream.particle_words(i as u64, 0))[0])
            .collect();
        let mut vel = vel;
        let kick = Kick {
            kind: &kind,
            vel: &mut vel,
            phi,
            acc_old: &acc,
            acc_new: &acc,
            rate_old: rate,
            rate_new: &rate_new,
            solute: true,
        };
        assert!(!gw.kick(kick, |_, _, _| true));
        *rate = rate_new;
    }

    /// The stationary variance of `n` modes over `steps` steps after `burn` (mean of φ² over
    /// modes and steps) and its standard error (the per-step mean over the independent modes is
    /// a series correlated over ~1/(kΔt) steps: [`monotone_sequence_stderr`]).
    fn stationary_variance(
        mut step: impl FnMut(u64, &mut [f64], &mut Vec<f64>),
        n: usize,
        burn: u64,
        steps: u64,
    ) -> (f64, f64) {
        let (mut phi, mut rate) = (vec![0.0; n], vec![0.0; n]);
        for t in 0..burn {
            step(t, &mut phi, &mut rate);
        }
        let series: Vec<f64> = (0..steps)
            .map(|t| {
                step(burn + t, &mut phi, &mut rate);
                phi.iter().map(|x| x * x).sum::<f64>() / n as f64
            })
            .collect();
        let mean = series.iter().sum::<f64>() / series.len() as f64;
        (mean, monotone_sequence_stderr(&series).0)
    }

    /// docs/validation.md, "the time step's part of the variances": with λ = ½ the
    /// Groot–Warren solute step samples a linear mode's stationary variance exactly at any stable
    /// Δt (y = φ + ½Δt R follows Euler–Maruyama's y′ = (1 − kΔt) y + σ√Δt ξ, and
    /// φ′ = (1 − kΔt/2) y + ½σ√Δt ξ: var φ = σ²/(2k)), where Euler–Maruyama's is
    /// 1/(1 − kΔt/2) of it and λ = 0.65's is low. At kΔt = 0.5 those are 4/3 and 40/43
    /// (the recursion's Lyapunov equation), each measured here to ~0.2 % (5σ tolerances).
    #[test]
    fn with_lambda_one_half_the_solute_step_samples_an_ou_mode_s_variance_exactly() {
        let (k, dt, n) = (1.0, 0.5, 2048);
        let gw = |lambda| GrootWarren { dt, lambda };
        let (half, sd) = stationary_variance(
            |t, phi, rate| ou_step(&gw(0.5), k, t, phi, rate),
            n,
            200,
            4096,
        );
        assert!((half - 1.0).abs() < 5.0 * sd, "λ = ½: {half} ± {sd}");
        assert!(sd < 0.003, "σ = {sd}: the test would not see a 1 % bias");
        // The same noise through Euler–Maruyama: 1/(1 − kΔt/2) = 4/3.
        let s = (2.0 * k / dt).sqrt();
        let (em, sd_em) = stationary_variance(
            |t, phi, _| {
                let stream = Stream::new(7, Purpose::Solute, t);
                for (i, x) in phi.iter_mut().enumerate() {
                    let xi = normals4(stream.particle_words(i as u64, 0))[0];
                    *x += dt * (-k * *x + s * xi);
                }
            },
            n,
            200,
            4096,
        );
        assert!(
            (em - 4.0 / 3.0).abs() < 5.0 * sd_em,
            "Euler–Maruyama: {em} ± {sd_em}"
        );
        // λ = 0.65 (Groot & Warren's DPD value): low. The stationary covariance of its (φ, R)
        // recursion (the discrete Lyapunov equation) at kΔt = 0.5 has var φ = 40/43 of σ²/(2k).
        let (gw65, sd65) = stationary_variance(
            |t, phi, rate| ou_step(&gw(0.65), k, t, phi, rate),
            n,
            200,
            4096,
        );
        assert!(
            (gw65 - 40.0 / 43.0).abs() < 5.0 * sd65,
            "λ = 0.65: {gw65} ± {sd65}"
        );
    }
}
