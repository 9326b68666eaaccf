//! The passes of a time step, each a method that reads and writes what its [`Pass`] says, and
//! the ordered lists that make a step ([`MOVING_STEP`]) and a force evaluation ([`EVALUATE`]).
//! The step is the list: adding a pass is a variant, its method and its place in the list.

use super::*;
use crate::integrate::groot_warren::{Drift, Kick};

/// One pass of a moving step. [`MOVING_STEP`] is the step, [`EVALUATE`] the force evaluation
/// (also run once at set-up). Each pass names what it reads and writes; the comments marked
/// *exchange* and *reduction* are where a distributed run (issue #18) communicates: a halo
/// exchange of the ghosts' values a pass reads, or a global reduction of what it decides on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    /// Reads v, a, R; writes r, ṽ, φ̃ (velocity-Verlet drift, MODEL §7). *Reduction*: the
    /// first particle that moved too far.
    Drift,
    /// Reads r, the walls; writes r, v, ṽ of particles across a wall plane (MODEL §6).
    /// *Reduction*: the crossings (and with `walls.guard = "stop"` the first). *Exchange* after:
    /// r, v, φ, h, ṽ, φ̃ (`Halo::Drifted`).
    WallGuard,
    /// Reads r, h and their values at the last build; writes the pair list (and the storage
    /// order). *Reduction*: the largest displacement and support growth. *Exchange*: migration
    /// and ghost positions at a rebuild.
    Neighbours,
    /// Keeps a, R and the wall influx of the last evaluation for the kick.
    KeepLast,
    /// Reads r, m, h, the pairs; writes ρ, ν and the wall factors. *Exchange* after: ρ, ν.
    Densities,
    /// Reads ν, r, h and their values at the last list build; writes h, ρ, ν (variable h with
    /// `smoothing.fixed_point_iterations` > 0 only: rounds of h from ν and the density sums
    /// again, towards MODEL §2's fixed point). *Reduction*: the list margin a round would use.
    /// *Exchange* after each round: ρ, ν.
    SmoothingFixedPoint,
    /// Reads ρ; writes p.
    Pressures,
    /// Reads r, ṽ, m, ρ, p, h, the wall factors; writes the pair forces and the solute pair
    /// constants (and adds the grad-h pair forces). *Exchange* before: ṽ, p (and ψ for grad-h).
    PairForces,
    /// Reads the pair forces, r, m, the body force; writes a′.
    Accelerations,
    /// Reads ν; writes h (variable h only, for the next step).
    SmoothingLengths,
    /// Reads φ̃, m, the pair constants; writes R′ and the wall influx (`groot_warren` solute
    /// only). *Exchange* before: φ̃, μ. *Reduction*: the wall influx.
    SoluteRates,
    /// Reads a, a′ (R, R′); writes v (φ); checks. *Reduction*: the first bad particle.
    Kick,
    /// Reads φ, m, ρ, the pairs; writes φ (the `split` solute step). *Exchange* before: φ, ρ.
    Solute,
    /// Reads the particles near the interfaces; splits and merges them (MODEL §8), then
    /// rebuilds the list and refreshes ρ and p. *Exchange*: the particles of an event across a
    /// subdomain boundary.
    SplitMerge,
}

/// The passes of one force evaluation, in order.
pub const EVALUATE: [Pass; 7] = [
    Pass::Densities,
    Pass::SmoothingFixedPoint,
    Pass::Pressures,
    Pass::PairForces,
    Pass::Accelerations,
    Pass::SmoothingLengths,
    Pass::SoluteRates,
];

/// The passes of a moving step (Groot–Warren velocity-Verlet, MODEL §7), in order.
pub const MOVING_STEP: [Pass; 14] = [
    Pass::Drift,
    Pass::WallGuard,
    Pass::Neighbours,
    Pass::KeepLast,
    Pass::Densities,
    Pass::SmoothingFixedPoint,
    Pass::Pressures,
    Pass::PairForces,
    Pass::Accelerations,
    Pass::SmoothingLengths,
    Pass::SoluteRates,
    Pass::Kick,
    Pass::Solute,
    Pass::SplitMerge,
];

impl Simulation {
    /// One force evaluation at the current positions: the passes [`EVALUATE`] (densities,
    /// pressures, pair forces, accelerations a′ with ṽ, smoothing lengths, solute rates R′ with
    /// φ̃); noise keyed by `step`.
    pub(super) fn evaluate(&mut self, flow: &mut Flow, step: u64) {
        for pass in EVALUATE {
            self.run_evaluation_pass(pass, flow, step);
        }
    }

    fn run_evaluation_pass(&mut self, pass: Pass, flow: &mut Flow, step: u64) {
        match pass {
            Pass::Densities => {
                self.densities_pass();
                self.comm.halo(Halo::Densities, &mut self.particles);
            }
            Pass::SmoothingFixedPoint => self.smoothing_fixed_point_pass(flow),
            Pass::Pressures => self.pressures_pass(flow),
            Pass::PairForces => self.pair_forces_pass(flow, step),
            Pass::Accelerations => self.accelerations_pass(flow),
            Pass::SmoothingLengths => self.smoothing_lengths_pass(),
            Pass::SoluteRates => self.solute_rates_pass(flow, step),
            _ => unreachable!("{pass:?} is not a pass of a force evaluation"),
        }
    }

    /// [`Pass::Densities`]: ρ and ν by summation (Eqs. (3), (34)), then the wall factors of the
    /// pairs at these positions.
    fn densities_pass(&mut self) {
        let owned = self.owned();
        compute_densities_with(
            &mut self.scratch.density,
            &mut self.particles,
            owned,
            &self.pairs,
            &self.spec.sim_box,
            self.spec.kernel,
        );
        self.update_boundary();
    }

    /// [`Pass::SmoothingFixedPoint`]: with a variable h and `smoothing.fixed_point_iterations`
    /// = k > 0, up to k rounds of h_i = h_0 ν_i^(−1/3) (MODEL §2) and the density sums at the new
    /// h, so that h, ρ and ν come closer to the fixed point h_i = h_0 ν_i(h)^(−1/3) at which the
    /// grad-h force is −∇ of the conservative energy (`grad_h`). Ghosts take the same h from the
    /// ν their owners sent, so every rank sets the same values. A round whose h would make
    /// 2·(largest displacement) + (largest support growth) since the list build reach the skin
    /// is not taken (some pair inside the new supports could be missing from the list); the next
    /// step's [`Pass::Neighbours`] then rebuilds, and the rounds go on from there.
    fn smoothing_fixed_point_pass(&mut self, flow: &Flow) {
        let spec = &self.spec;
        if !spec.smoothing.variable || spec.smoothing.fixed_point_iterations == 0 {
            return;
        }
        let (h0, kernel, skin) = (spec.smoothing.h0, spec.kernel, spec.neighbour.skin);
        let displacement = 2.0 * self.largest_displacement(flow);
        for _ in 0..spec.smoothing.fixed_point_iterations {
            let ps = &self.particles;
            let h: Vec<f64> = (0..ps.len())
                .map(|i| match ps.kind[i] {
                    Kind::Fluid => h0 * ps.nu[i].cbrt().recip(),
                    _ => ps.h[i],
                })
                .collect();
            let growth = self.comm.max(support_growth(kernel, &h, &flow.ref_h));
            if displacement + growth >= skin {
                break;
            }
            self.particles.h = h;
            self.densities_pass();
            self.comm.halo(Halo::Densities, &mut self.particles);
        }
    }

    /// The largest distance a particle (owned or ghost) has moved since the list build, the
    /// same on every rank.
    fn largest_displacement(&self, flow: &Flow) -> f64 {
        let max_disp2 = self
            .particles
            .pos
            .par_iter()
            .zip(&flow.ref_pos)
            .map(|(r, r0)| (0..3).map(|k| (r[k] - r0[k]).powi(2)).sum::<f64>())
            .reduce(|| 0.0, f64::max);
        self.comm.max(max_disp2).sqrt()
    }

    /// [`Pass::Pressures`]: p(ρ) per particle.
    fn pressures_pass(&mut self, flow: &mut Flow) {
        let n = self.particles.len();
        let spec = &self.spec;
        let ps = &self.particles;
        flow.pressure.resize(n, 0.0);
        flow.pressure
            .par_iter_mut()
            .zip(&ps.rho)
            .for_each(|(p, &rho)| *p = pressure(&spec.fluid.eos, rho));
    }

    /// [`Pass::PairForces`]: the pressure, viscous (with ṽ and the walls' β) and random pair
    /// forces, the solute pair constants c_ij from the same F, and the grad-h pair forces.
    fn pair_forces_pass(&mut self, flow: &mut Flow, step: u64) {
        let spec = &self.spec;
        let boundary = self.boundary.as_ref();
        let ps = &self.particles;
        // Solute pair constants: keys once per list build, c_ij from the force pass's F.
        let sp = &mut self.solute_pairs;
        if let Some(params) = spec.solute.as_ref() {
            if sp.keys_of_build != Some(self.counters.list_builds) {
                sp.build_keys(ps, &self.pairs, params.noise_sign());
                sp.keys_of_build = Some(self.counters.list_builds);
            }
            sp.coeff.resize(self.pairs.len(), 0.0);
        }
        flow.pair_force.resize(self.pairs.len(), V3::default());
        let inputs = ForceInputs {
            pos: &ps.pos,
            vel: &self.particles.vel_pred,
            mass: &ps.mass,
            rho: &ps.rho,
            p: &flow.pressure,
            h: &ps.h,
            tag: &ps.tag,
            beta: boundary.map(|b| b.velocity.as_slice()),
        };
        let noise = (spec.fluid.temperature > 0.0).then(|| {
            (
                Stream::new(spec.run.seed, Purpose::Velocity, step),
                spec.run.dt,
            )
        });
        pair_forces(
            &flow.params,
            &self.pairs,
            &spec.sim_box,
            spec.kernel,
            &inputs,
            noise,
            &mut flow.pair_force,
            spec.solute.is_some().then_some(sp.coeff.as_mut_slice()),
            &mut self.scratch.force,
        );
        if spec.smoothing.variable && spec.smoothing.grad_h {
            let scratch = &mut self.scratch.grad_h;
            crate::grad_h::prepare(
                ps,
                &flow.pressure,
                &self.pairs,
                &spec.sim_box,
                spec.kernel,
                scratch,
            );
            // The ghosts' ψ from their owners (a ghost's list lacks its ghost partners).
            self.comm.halo_values(scratch.psi_mut());
            crate::grad_h::add_pair_forces(
                ps,
                &self.pairs,
                &spec.sim_box,
                spec.kernel,
                &mut flow.pair_force,
                scratch,
            );
        }
    }

    /// [`Pass::Accelerations`]: the antisymmetric reduction of the pair forces, the walls'
    /// repulsion and the body force (a run-time control) → a′.
    ///
    /// Only the owned particles: a ghost's pairs are incomplete, and what a ghost needs of the
    /// step (r, v, ṽ after the next drift) comes from its owner, so its a′ is left as it was.
    fn accelerations_pass(&mut self, flow: &mut Flow) {
        let (n, owned) = (self.particles.len(), self.owned());
        flow.force.resize(n, V3::default());
        reduce_antisymmetric(
            &self.pairs.incidence,
            &flow.pair_force,
            &mut flow.force[..owned],
        );
        let g = self.controls.body_force;
        let walls = self.walls.any().then_some(&self.walls);
        let force = &flow.force;
        let ps = &mut self.particles;
        let (mass, kind, pos) = (&ps.mass, &ps.kind, &ps.pos);
        ps.acc[..owned]
            .par_chunks_mut(PARTICLE_CHUNK)
            .enumerate()
            .for_each(|(c, acc)| {
                for (k, a) in acc.iter_mut().enumerate() {
                    let i = c * PARTICLE_CHUNK + k;
                    let m = mass[i];
                    *a = if kind[i] == Kind::Fluid {
                        let mut f = force[i].0;
                        if let Some(walls) = walls {
                            let fw = repulsion(pos[i], walls);
                            f = [f[0] + fw[0], f[1] + fw[1], f[2] + fw[2]];
                        }
                        [f[0] / m + g[0], f[1] / m + g[1], f[2] / m + g[2]]
                    } else {
                        [0.0; 3]
                    };
                }
            });
    }

    /// [`Pass::SmoothingLengths`]: with a variable h (MODEL §2), h_i = h_0 ν_i^(−1/3) from this
    /// density pass, used from the next step on.
    fn smoothing_lengths_pass(&mut self) {
        let n = self.particles.len();
        let spec = &self.spec;
        if spec.smoothing.variable {
            // MODEL §2: h_i = h_0 ν_i^(−1/3) from this density pass, used from the next step on.
            let h0 = spec.smoothing.h0;
            let owned = self.comm.owned().unwrap_or(n);
            let ps = &mut self.particles;
            let mut residual = 0.0_f64;
            for i in 0..n {
                if ps.kind[i] == Kind::Fluid {
                    let h = h0 * ps.nu[i].cbrt().recip();
                    if i < owned {
                        residual = residual.max((h - ps.h[i]).abs() / ps.h[i]);
                    }
                    ps.h[i] = h;
                }
            }
            self.smoothing_residual = residual;
        }
    }

    /// [`Pass::SoluteRates`]: with `solute_integrator = "groot_warren"`, the solute rates R′ (with
    /// φ̃) and the wall influx; zero rates otherwise.
    fn solute_rates_pass(&mut self, flow: &mut Flow, step: u64) {
        let n = self.particles.len();
        let spec = &self.spec;
        let boundary = self.boundary.as_ref();
        let sp = &self.solute_pairs;
        let ps = &mut self.particles;
        let gw_solute = spec.run.solute_integrator == SoluteIntegrator::GrootWarren;
        if let Some(params) = spec.solute.as_ref().filter(|_| gw_solute) {
            let dt = spec.run.dt;
            flow.mu.resize(n, 0.0);
            flow.flux.resize(self.pairs.len(), 0.0);
            if params.scheme == Scheme::Generic {
                chemical_potentials(params, &ps.phi_pred, &ps.mass, &mut flow.mu);
            }
            let w = Increments::Draw {
                stream: Stream::new(spec.run.seed, Purpose::Solute, step),
                sqrt_dt: dt.sqrt(),
            };
            pair_fluxes(
                params,
                &self.pairs,
                sp,
                boundary,
                &ps.phi_pred,
                &ps.mass,
                &flow.mu,
                w,
                dt,
                &mut flow.flux,
            );
            flow.wall_rate = boundary.map_or(0.0, |b| b.wall_influx(&flow.flux, &*self.comm)) / dt;
            let inc = &self.pairs.incidence;
            let flux = &flow.flux;
            let (kind, mass) = (&ps.kind, &ps.mass);
            // The owned particles' R′ (a ghost's comes from its owner with φ̃ after the drift).
            let owned = self.comm.owned().unwrap_or(n);
            ps.rate[..owned]
                .par_iter_mut()
                .enumerate()
                .for_each(|(i, r)| {
                    *r = if kind[i] == Kind::Fluid {
                        net_flux(inc.of(i), flux) / (mass[i] * dt)
                    } else {
                        0.0
                    };
                });
        }
    }

    /// A moving step: the passes of [`MOVING_STEP`], in order (MODEL §7).
    pub(super) fn step_moving(&mut self, flow: &mut Flow) -> Result<SoluteStepReport, StepError> {
        let step = self.counters.steps;
        let mut report = SoluteStepReport::default();
        for pass in MOVING_STEP {
            match pass {
                Pass::Drift => self.drift_pass(flow, step)?,
                Pass::WallGuard => {
                    self.wall_guard_pass(step)?;
                    self.comm.halo(Halo::Drifted, &mut self.particles);
                }
                Pass::Neighbours => self.neighbours_pass(flow, step)?,
                Pass::KeepLast => {
                    flow.acc_old.clone_from(&self.particles.acc);
                    flow.rate_old.clone_from(&self.particles.rate);
                    flow.wall_rate_old = flow.wall_rate;
                }
                Pass::Densities
                | Pass::SmoothingFixedPoint
                | Pass::Pressures
                | Pass::PairForces
                | Pass::Accelerations
                | Pass::SmoothingLengths
                | Pass::SoluteRates => self.run_evaluation_pass(pass, flow, step + 1),
                Pass::Kick => report.excursions = self.kick_pass(flow, step)?,
                Pass::Solute => {
                    // The split solute step reads the ghosts' φ (nothing else does here).
                    if self.spec.solute.is_some()
                        && self.spec.run.solute_integrator == SoluteIntegrator::Split
                    {
                        self.comm.halo(Halo::Solute, &mut self.particles);
                    }
                    report = self.solute_pass(flow, step, report.excursions)?;
                }
                Pass::SplitMerge => self.split_merge(flow)?,
            }
        }
        Ok(report)
    }

    /// [`Pass::Drift`]: r ← r + Δt v + ½Δt² a; ṽ = v + λΔt a, φ̃ = φ + λΔt R; a displacement
    /// over half the smallest support stops the run.
    fn drift_pass(&mut self, flow: &mut Flow, step: u64) -> Result<(), StepError> {
        // The smallest h of the whole system (a minimum, exact in any order of the ranks).
        let h_min = -self.comm.max(
            -self
                .particles
                .h
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min),
        );
        let half_support = 0.5 * self.spec.kernel.support(h_min);
        // Positions, predicted velocities and mass fractions.
        let checked = self.owned();
        let ps = &mut self.particles;
        let too_far = flow.integrator.drift(
            Drift {
                kind: &ps.kind,
                pos: &mut ps.pos,
                vel: &ps.vel,
                phi: &ps.phi,
                acc: &ps.acc,
                rate: &ps.rate,
                vel_pred: &mut ps.vel_pred,
                phi_pred: &mut ps.phi_pred,
                checked,
            },
            half_support,
        );
        let error = too_far.map(|(i, d)| StepError::Unstable {
            step,
            tag: ps.tag[i],
            what: format!(
                "moved {:.3} in one step, more than half the smallest kernel support ({half_support:.3}); reduce run.dt",
                crate::integrate::Readable(d)
            ),
        });
        self.fail_together(step, error)
    }

    /// Every rank stops with the same error when any rank found one: the error about the smallest
    /// tag, its owner's message on the others ([`StepError::Elsewhere`]). One process: `error`.
    /// Collective.
    pub(super) fn fail_together(
        &self,
        step: u64,
        error: Option<StepError>,
    ) -> Result<(), StepError> {
        if self.comm.ranks() == 1 {
            return error.map_or(Ok(()), Err);
        }
        if !self.comm.any(error.is_some()) {
            return Ok(());
        }
        let tag = self
            .comm
            .min_u64(error.as_ref().map_or(u64::MAX, StepError::tag));
        let mine = error.filter(|e| e.tag() == tag);
        let text = mine.as_ref().map(ToString::to_string).unwrap_or_default();
        let said = self.comm.all_gather(text.into_bytes());
        Err(mine.unwrap_or_else(|| StepError::Elsewhere {
            step,
            tag,
            message: said
                .into_iter()
                .map(|b| String::from_utf8_lossy(&b).into_owned())
                .find(|m| !m.is_empty())
                .unwrap_or_else(|| format!("step {step}: another rank stopped the run")),
        }))
    }

    /// [`Pass::WallGuard`]: a fluid particle found across a wall plane is reflected back (or the
    /// run stops, `walls.guard = "stop"`), and counted (over all ranks). Each rank reflects its
    /// own; the ghosts get the reflected r, v, ṽ with the [`Halo::Drifted`] exchange after it.
    fn wall_guard_pass(&mut self, step: u64) -> Result<(), StepError> {
        if !self.walls.any() {
            return Ok(());
        }
        // No penetration (MODEL §6): a fluid particle across a wall plane is reflected back (or
        // the run stops), and counted.
        let found = crossings(&self.particles, self.owned(), &self.walls);
        self.counters.wall_crossings += self.comm.sum_u64(found.len() as u64);
        if self.walls.params.guard == WallGuard::Stop {
            let error = found.first().map(|c| StepError::Unstable {
                step,
                tag: c.tag,
                what: format!(
                    "crossed the plane of the wall of lattice.{} by {:.4} (walls.guard = \"stop\"); reduce run.dt, or raise the wall pressure (eos.background_pressure)",
                    c.wall, c.depth
                ),
            });
            self.fail_together(step, error)?;
        }
        let ps = &mut self.particles;
        for c in found {
            let Some(wall) = self.walls.by_group[c.wall] else {
                continue;
            };
            let i = c.index;
            reflect(
                &mut ps.pos[i],
                &mut [&mut ps.vel[i], &mut ps.vel_pred[i]],
                &wall.spec,
                &self.spec.sim_box,
            );
        }
        Ok(())
    }

    /// [`Pass::Neighbours`]: the Verlet list rebuilt (and the storage re-sorted every
    /// `sort_every` builds) when some pair inside the support could be missing.
    fn neighbours_pass(&mut self, flow: &mut Flow, step: u64) -> Result<(), StepError> {
        // every pair within max(2h_i, 2h_j) now must have been within
        // max(2h_i, 2h_j) + skin at the build: rebuild when 2·max displacement + the largest growth
        // of a support reaches the skin.
        let displacement = self.largest_displacement(flow);
        let growth = self.comm.max(support_growth(
            self.spec.kernel,
            &self.particles.h,
            &flow.ref_h,
        ));
        let skin = self.spec.neighbour.skin;
        if 2.0 * displacement + growth >= skin {
            self.rebuild_moving(flow, step, "")?;
        }
        Ok(())
    }

    /// [`Pass::Kick`]: v ← v + ½Δt (a + a′) (and φ with `groot_warren` solute); the checks
    /// (non-finite values, densities outside [ρ_0/4, 4ρ_0]). Returns the φ excursions.
    fn kick_pass(&mut self, flow: &mut Flow, step: u64) -> Result<u64, StepError> {
        let (acc_old, rate_old) = (&flow.acc_old, &flow.rate_old);
        let owned = self.owned();
        // Correct velocities and mass fractions.
        let ps = &mut self.particles;
        let rho0 = self.spec.fluid.eos.density;
        let gw_solute = self.spec.solute.is_some()
            && self.spec.run.solute_integrator == SoluteIntegrator::GrootWarren;
        let rho = &ps.rho;
        let sane = |v: &[f64; 3], phi: f64, i: usize| {
            (!gw_solute || (0.0..=1.0).contains(&phi))
                && v.iter().all(|x| x.is_finite())
                && rho[i] >= rho0 / DENSITY_SANITY
                && rho[i] <= rho0 * DENSITY_SANITY
        };
        // The update in fixed chunks of particles; a chunk reports whether something is wrong,
        // and then the serial scan below names it exactly as before.
        let suspect = flow.integrator.kick(
            Kick {
                kind: &ps.kind,
                vel: &mut ps.vel,
                phi: &mut ps.phi,
                acc_old,
                acc_new: &ps.acc,
                rate_old,
                rate_new: &ps.rate,
                solute: gw_solute,
            },
            sane,
        );
        let mut bad: Option<(usize, &'static str, f64)> = None;
        let mut excursions = 0u64;
        let suspect = self.comm.any(suspect);
        for i in (0..owned).filter(|_| suspect) {
            if ps.kind[i] != Kind::Fluid {
                continue;
            }
            if gw_solute && !(0.0..=1.0).contains(&ps.phi[i]) {
                excursions += 1;
                bad.get_or_insert((i, "solute mass fraction", ps.phi[i]));
            }
            let v = ps.vel[i];
            if !(v[0].is_finite() && v[1].is_finite() && v[2].is_finite()) {
                bad = Some((i, "velocity", v[0] + v[1] + v[2]));
            }
            let rho = ps.rho[i];
            if !(rho >= rho0 / DENSITY_SANITY && rho <= rho0 * DENSITY_SANITY) {
                bad.get_or_insert((i, "mass density", rho));
            }
        }
        let error = bad.map(|(i, what, value)| {
            let tag = ps.tag[i];
            match what {
                "solute mass fraction" if value.is_finite() => StepError::PhiOutOfBounds {
                    step,
                    tag,
                    phi: value,
                    why: "with moving particles (no sub-stepping there yet); reduce run.dt",
                },
                "mass density" if value.is_finite() => StepError::Unstable {
                    step,
                    tag,
                    what: format!(
                        "mass density {value:.4} is outside [{:.3}, {:.3}] (ρ_0/{DENSITY_SANITY}, {DENSITY_SANITY}ρ_0); reduce run.dt or check the equation of state",
                        rho0 / DENSITY_SANITY,
                        rho0 * DENSITY_SANITY
                    ),
                },
                _ => StepError::NonFinite {
                    step,
                    tag,
                    quantity: what,
                    value,
                },
            }
        });
        self.fail_together(step, error)?;
        Ok(excursions)
    }

    /// [`Pass::Solute`]: with `solute_integrator = "split"` (the default), one Euler–Maruyama
    /// step of φ at the new positions (with the bridge sub-steps); the report of the step.
    fn solute_pass(
        &mut self,
        flow: &mut Flow,
        step: u64,
        excursions: u64,
    ) -> Result<SoluteStepReport, StepError> {
        let dt = self.spec.run.dt;
        // Operator-split solute step at the new positions (default).
        if self.spec.run.solute_integrator == SoluteIntegrator::Split
            && let Some(report) = self.solute_euler_maruyama(step)
        {
            return report;
        }
        Ok(SoluteStepReport {
            excursions,
            refinements: 0,
            wall_solute: 0.5 * dt * (flow.wall_rate_old + flow.wall_rate),
        })
    }
}

/// The largest growth of a support since the list build, support(h_i) − support(h_i at the
/// build), over this rank's particles (0 when none grew).
fn support_growth(kernel: crate::kernel::KernelKind, h: &[f64], h_at_build: &[f64]) -> f64 {
    h.iter()
        .zip(h_at_build)
        .map(|(&h, &h0)| kernel.support(h) - kernel.support(h0))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moving_step_runs_every_pass_once_with_the_evaluation_in_one_piece() {
        for (k, p) in MOVING_STEP.iter().enumerate() {
            assert!(!MOVING_STEP[k + 1..].contains(p), "{p:?} twice");
        }
        assert!(
            MOVING_STEP
                .windows(EVALUATE.len())
                .any(|w| w == EVALUATE.as_slice()),
            "the force evaluation is not contiguous in the step"
        );
        let at = |p: Pass| MOVING_STEP.iter().position(|&q| q == p).unwrap();
        assert!(at(Pass::Neighbours) < at(Pass::Densities));
        assert!(at(Pass::KeepLast) < at(Pass::Accelerations));
        assert!(at(Pass::Accelerations) < at(Pass::Kick));
    }
}
