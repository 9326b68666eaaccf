//! Multiscale (MODEL §8): split/merge across two interfaces in a periodic box conserves mass,
//! momentum and solute to round-off, keeps the trajectory independent of the thread count, and
//! the variable smoothing length settles at h = h_0 ν^(−1/3) (6.0 fine, 7.5 coarse).

use mesomix_engine::geometry::SimBox;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::multiscale::{
    Changes, MERGE_BALL, PlanContext, SplitMergeReport, apply_changes, plan,
};
use mesomix_engine::particles::Particles;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;

/// The paper's Sec. V set-up, 25 wide: fine m = 100 (a = 5) in z < 50, coarse m = 200 (a = 6.25)
/// above, interfaces centred at 54.5 (fine below) and 4.5 (fine above, through the periodic
/// boundary), variable h.
fn sec5(width: f64, background_pressure: f64, seed: u64) -> SimSpec {
    let lat = |z0: f64, z1: f64, a: f64, m: f64, h: f64| {
        let cells = [
            (width / a).round() as usize,
            (width / a).round() as usize,
            ((z1 - z0) / a).round() as usize,
        ];
        slab(width, (z0, z1), cells, m, h)
    };
    // The default of input files: Boltzmann placement among 32 candidates.
    let iface = |center: f64, fine_below: bool| {
        InterfaceSpec::paper(2, center, fine_below, 100.0).boltzmann(32)
    };
    SimSpec {
        sim_box: SimBox::new([width, width, 100.0], [true; 3]),
        kernel: KernelKind::CubicSpline,
        fluid: FluidParams {
            temperature: 1.0,
            molecule_mass: 1.0,
            diffusivity: 1.0,
            shear_viscosity: 1.9,
            bulk_viscosity: 0.9,
            eos: Eos {
                background_pressure,
                ..Eos::default()
            },
            body_force: [0.0; 3],
        },
        solute: Some(SoluteParams {
            scheme: Scheme::Generic,
            entropy: Entropy::Binomial,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Substep { max_depth: 30 },
            antithetic: false,
        }),
        lattices: vec![
            lat(0.0, 50.0, 5.0, 100.0, 6.0),
            lat(50.0, 100.0, 6.25, 200.0, 7.5),
        ],
        run: RunParams {
            motion: Motion::Moving,
            dt: 0.02,
            seed,
            integrator: Integrator::default(),
            solute_integrator: SoluteIntegrator::default(),
        },
        neighbour: NeighbourParams::default(),
        walls: WallParams::default(),
        smoothing: SmoothingParams {
            variable: true,
            h0: 1.2,
            grad_h: false,
            fixed_point_iterations: 0,
        },
        interfaces: vec![iface(54.5, true), iface(4.5, false)],
    }
}

/// The Sec. V box started all fine (m = 100, a = 5) with split factor `n`: the coarse region
/// builds by merging.
fn all_fine(width: f64, n: u32, seed: u64) -> SimSpec {
    let mut spec = sec5(width, 0.0, seed);
    let cells = (width / 5.0).round() as usize;
    spec.lattices = vec![whole_box(width, [cells, cells, 20], 100.0, 6.0)];
    for f in &mut spec.interfaces {
        f.split = n;
    }
    spec
}

/// One thermal lattice (φ = 0.4) of mass `m` filling the W × W × 100 box.
fn whole_box(width: f64, cells: [usize; 3], m: f64, h: f64) -> LatticeSpec {
    slab(width, (0.0, 100.0), cells, m, h)
}

/// A thermal lattice (φ = 0.4) of mass `m` filling W × W × (z0, z1).
fn slab(width: f64, (z0, z1): (f64, f64), cells: [usize; 3], m: f64, h: f64) -> LatticeSpec {
    LatticeSpec {
        lo: [0.0, 0.0, z0],
        hi: [width, width, z1],
        cells,
        mass: m,
        phi: 0.4,
        velocity: InitialVelocity::Thermal,
        smoothing_length: h,
        alternate_mass: None,
        arrangement: Default::default(),
        wall: None,
    }
}

/// A simulation of `spec` after `steps` steps.
fn run_for(spec: SimSpec, steps: u64) -> Simulation {
    let mut sim = Simulation::new(spec).unwrap();
    for _ in 0..steps {
        sim.step().unwrap();
    }
    sim
}

/// The paper's rules (Eq. (32) placement) on the same box.
fn paper_rules(mut spec: SimSpec) -> SimSpec {
    for f in &mut spec.interfaces {
        *f = InterfaceSpec::paper(f.axis, f.center, f.fine_below, f.fine_mass);
    }
    spec
}

#[test]
fn split_and_merge_conserve_mass_momentum_and_solute() {
    conserves(sec5(25.0, 0.0, 5));
    conserves(paper_rules(sec5(25.0, 0.0, 5)));
}

/// The grad-h pair force (`smoothing.grad_h`) is antisymmetric: with it splits and merges still
/// keep mass, momentum and solute to round-off.
#[test]
fn split_and_merge_conserve_with_the_grad_h_force() {
    let mut spec = sec5(25.0, 0.0, 5);
    spec.smoothing.grad_h = true;
    conserves(spec);
}

fn conserves(spec: SimSpec) {
    let mut sim = Simulation::new(spec).unwrap();
    let ps = sim.particles();
    let (m0, s0) = (ps.fluid_mass(), ps.solute());
    let p_scale: f64 = ps
        .fluid_indices()
        .map(|i| ps.mass[i] * ps.vel[i][0].abs())
        .sum();
    let p0 = ps.momentum();
    // Smoothing lengths of new particles at birth and one step later (MODEL §2: the update
    // h = h_0 ν^(−1/3) must leave them where they were born, up to the neighbours' motion).
    let mut born: Vec<(u64, f64)> = Vec::new();
    let (mut jump, mut tracked) = (0.0, 0.0);
    for _ in 0..4000 {
        let first_new = sim.particles().next_tag();
        sim.step().unwrap();
        let ps = sim.particles();
        for (t, h) in born.drain(..) {
            if let Some(i) = (0..ps.len()).find(|&i| ps.tag[i] == t) {
                jump += (ps.h[i] / h - 1.0).abs();
                tracked += 1.0;
            }
        }
        born.extend(
            (0..ps.len())
                .filter(|&i| ps.tag[i] >= first_new)
                .map(|i| (ps.tag[i], ps.h[i])),
        );
    }
    let jump = jump / tracked;
    eprintln!("mean |h(birth + 1 step)/h(birth) − 1| = {jump:.5} over {tracked} new particles");
    // Measured 0.0005; h/n^(1/3) and n^(1/3) h̄ at birth gave 0.17–0.34.
    assert!(tracked > 20.0 && jump < 0.01, "{jump} over {tracked}");
    let c = sim.counters();
    eprintln!(
        "splits {} merges {} clipped {} waiting {}; N = {}",
        c.splits,
        c.merges,
        c.split_clips,
        c.merge_waits,
        sim.particles().len()
    );
    assert!(c.splits > 10 && c.merges > 10, "{c:?}");
    let ps = sim.particles();
    assert!((ps.fluid_mass() - m0).abs() <= 1e-12 * m0);
    assert!((ps.solute() - s0).abs() <= 1e-12 * s0, "solute");
    let p = ps.momentum();
    for k in 0..3 {
        assert!((p[k] - p0[k]).abs() <= 1e-10 * p_scale, "momentum {p:?}");
    }
    // Tags are unique.
    let mut tags = ps.tag.clone();
    tags.sort_unstable();
    tags.dedup();
    assert_eq!(tags.len(), ps.len());
}

#[test]
fn variable_smoothing_length_settles_at_the_paper_values() {
    // MODEL §2: h = 1.2 ν^(−1/3) with the self term gives 6.0 (m = 100) and 7.5 (m = 200) in the
    // bulk of each region (±2 %: density fluctuations of the melted fluid).
    let sim = run_for(sec5(25.0, 0.0, 6), 500);
    let ps = sim.particles();
    for (m, want) in [(100.0, 6.0), (200.0, 7.5)] {
        let hs: Vec<f64> = ps
            .fluid_indices()
            .filter(|&i| ps.mass[i] == m)
            .filter(|&i| {
                let z = ps.pos[i][2];
                if m == 100.0 {
                    z > 15.0 && z < 40.0
                } else {
                    z > 65.0 && z < 90.0
                }
            })
            .map(|i| ps.h[i])
            .collect();
        let mean = hs.iter().sum::<f64>() / hs.len() as f64;
        eprintln!("m = {m}: ⟨h⟩ = {mean:.4} over {}", hs.len());
        assert!((mean / want - 1.0).abs() < 0.02, "m = {m}: h = {mean}");
    }
}

/// `smoothing.fixed_point_iterations` brings h to MODEL §2's fixed point h = h_0 ν(h)^(−1/3).
/// One round of the map h ↦ h_0 ν(h)^(−1/3) multiplies an error δ ln h by its derivative
/// d ln h′/d ln h = −(h/3ν) ∂ν/∂h = 1 − Ω (grad_h's Ω), which is small where the kernel's
/// support holds many neighbours (ν barely depends on h at fixed density), so each round must cut
/// the residual by a large factor; with no round the residual is h's change in one step.
#[test]
fn rounds_of_the_smoothing_length_reach_its_fixed_point() {
    let mean_residual = |k: u32| {
        let mut spec = sec5(25.0, 0.0, 6);
        spec.smoothing.fixed_point_iterations = k;
        let mut sim = Simulation::new(spec).unwrap();
        let mut sum = 0.0;
        for step in 0..200 {
            sim.step().unwrap();
            if step >= 100 {
                sum += sim.smoothing_residual();
            }
        }
        sum / 100.0
    };
    let r: Vec<f64> = (0..3).map(mean_residual).collect();
    eprintln!("largest relative h residual, mean over steps 100–200: {r:?}");
    // The self term alone gives 1 − Ω = W(0, h)/ν = 1/(1.2³ π) = 0.18 for the cubic spline at
    // h = 1.2 a (ν = a⁻³); the neighbours' part of ν is nearly independent of h in a fluid.
    assert!(r[0] > 0.0);
    assert!(r[1] < 0.25 * r[0], "{r:?}");
    assert!(r[2] < 0.25 * r[1], "{r:?}");
}

#[test]
fn multiscale_trajectory_is_independent_of_thread_count() {
    // With and without the grad-h force (its own gathers and pair loop).
    for grad_h in [false, true] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut spec = sec5(25.0, 0.0, 7);
                spec.smoothing.grad_h = grad_h;
                let mut sim = Simulation::new(spec).unwrap();
                for _ in 0..400 {
                    sim.step().unwrap();
                }
                let c = sim.counters();
                (trajectory_hash(sim.particles()), c.splits, c.merges)
            })
        };
        let one = run(1);
        assert!(one.1 > 0 && one.2 > 0, "grad_h = {grad_h}: {one:?}");
        assert_eq!(one, run(2), "grad_h = {grad_h}");
        assert_eq!(one, run(3), "grad_h = {grad_h}");
    }
}

#[test]
fn an_antithetic_partner_moves_the_same_particles_and_mirrors_phi() {
    // `concentration.antithetic` flips every solute noise increment. Nothing that moves the
    // particles or fires an event reads φ, so the partner has the same positions, velocities,
    // splits and merges, bit for bit; with the `paper` scheme's linear drift, φ − φ̄ is odd in
    // the noise to first order: after one step from a uniform φ̄ exactly (G_ij is the same in
    // both), after many to O(ξ²), which is what makes the pair's average a low-variance probe of
    // the exact ⟨φ_i⟩ = φ̄ (docs/validation.md, Sec. V).
    let run = |antithetic: bool, steps: u64| {
        let mut spec = sec5(25.0, 0.0, 11);
        let solute = spec.solute.as_mut().unwrap();
        solute.scheme = Scheme::Paper;
        solute.entropy = Entropy::Stirling;
        solute.antithetic = antithetic;
        run_for(spec, steps)
    };
    let phi_bar = 0.4;
    for steps in [1, 300] {
        let (a, b) = (run(false, steps), run(true, steps));
        let (ca, cb) = (a.counters(), b.counters());
        assert_eq!((ca.splits, ca.merges), (cb.splits, cb.merges));
        assert!(steps == 1 || ca.splits > 0 && ca.merges > 0, "{ca:?}");
        let (pa, pb) = (a.particles(), b.particles());
        assert_eq!(pa.tag, pb.tag);
        assert_eq!(pa.pos, pb.pos);
        assert_eq!(pa.vel, pb.vel);
        let fluid: Vec<usize> = pa.fluid_indices().collect();
        let (mut odd, mut even, mut size) = (0.0_f64, 0.0_f64, 0.0_f64);
        for &i in &fluid {
            let (da, db) = (pa.phi[i] - phi_bar, pb.phi[i] - phi_bar);
            assert!(
                da != 0.0,
                "particle {i}: no solute noise after {steps} steps"
            );
            odd = odd.max((da + db).abs());
            even = even.max((da - db).abs());
            size = size.max(da.abs());
        }
        if steps == 1 {
            // φ̄ ± x rounded: a few ulps of φ̄.
            assert!(odd < 1e-15, "after one step |δφ⁺ + δφ⁻| ≤ {odd:e}");
        } else {
            // The second-order part: |δφ| · |∂ ln G/∂φ| · |δφ| ~ 0.4 · 0.05² ≈ 1e-3 of φ̄'s
            // scale at most; held to a fifth of the largest |δφ| (it fails if the sign flip is
            // missing anywhere: then δφ⁺ + δφ⁻ ≈ 2δφ).
            assert!(
                odd < 0.2 * size,
                "|δφ⁺ + δφ⁻| ≤ {odd:e} against |δφ| ≤ {size:e}"
            );
        }
        assert!(even > 0.0);
    }
}

#[test]
fn split_factor_three_builds_the_coarse_region_by_merging_and_conserves() {
    // General n (MODEL §8): start all fine; fine particles on the coarse side merge in threes.
    let spec = all_fine(25.0, 3, 9);
    let mut sim = Simulation::new(spec).unwrap();
    let ps = sim.particles();
    let (m0, s0) = (ps.fluid_mass(), ps.solute());
    for _ in 0..1500 {
        sim.step().unwrap();
    }
    let ps = sim.particles();
    let coarse = ps.fluid_indices().filter(|&i| ps.mass[i] == 300.0).count();
    let c = sim.counters();
    eprintln!(
        "n = 3: {coarse} coarse particles, {} merges, {} splits",
        c.merges, c.splits
    );
    assert!(coarse > 50, "{c:?}");
    // Coarse particles sit on the coarse side (z > 54.5 + 1.5 or z < 4.5 − 1.5), up to those
    // that drifted into the overlap zone.
    assert!((ps.fluid_mass() - m0).abs() <= 1e-12 * m0);
    assert!((ps.solute() - s0).abs() <= 1e-12 * s0);
}

/// The Sec. V box with every fluid particle given an extra velocity `u` along z: the fluid streams
/// through both interfaces (fine → coarse merges at z = 54.5, coarse → fine splits at z = 4.5), so
/// splits and merges go on at a steady rate: u W² ν_c splits and u W² ν_f / 2 merges per unit
/// time (ν_f = 1/125, ν_c = 1/244 the fine and coarse number densities), beside the thermal ones.
/// Mass, solute and momentum (now M u along z) must stay constant to round-off.
fn streaming_conservation(width: f64, u: f64, steps: u64, seed: u64) -> (u64, u64, f64) {
    let mut sim = Simulation::new_with(sec5(width, 0.0, seed), |ps| {
        for i in 0..ps.len() {
            ps.vel[i][2] += u;
        }
    })
    .unwrap();
    let ps = sim.particles();
    let (m0, s0, p0) = (ps.fluid_mass(), ps.solute(), ps.momentum());
    let p_scale: f64 = ps
        .fluid_indices()
        .map(|i| ps.mass[i] * ps.vel[i].iter().map(|v| v.abs()).sum::<f64>())
        .sum();
    let mut worst = 0.0f64;
    for k in 0..steps {
        sim.step().unwrap();
        if k % 100 == 99 || k + 1 == steps {
            let ps = sim.particles();
            let p = ps.momentum();
            let dev = [
                (ps.fluid_mass() - m0).abs() / m0,
                (ps.solute() - s0).abs() / s0,
                (0..3).map(|d| (p[d] - p0[d]).abs()).fold(0.0, f64::max) / p_scale,
            ];
            worst = dev.iter().fold(worst, |a, &b| a.max(b));
        }
    }
    let c = sim.counters();
    eprintln!(
        "W = {width}, u = {u}, {steps} steps: splits {} merges {} clipped {} waiting {}; N = {}; \
         worst relative drift of mass, solute, momentum {worst:.2e}",
        c.splits,
        c.merges,
        c.split_clips,
        c.merge_waits,
        sim.particles().len()
    );
    (c.splits, c.merges, worst)
}

#[test]
fn a_fluid_streaming_through_the_interfaces_splits_merges_and_conserves() {
    // W = 25, u = 0.5, 3000 steps of 0.02 (60 time units): ≈ 77 splits and 75 merges from the
    // stream alone.
    let (splits, merges, worst) = streaming_conservation(25.0, 0.5, 3000, 11);
    assert!(
        splits > 50 && merges > 50,
        "{splits} splits, {merges} merges"
    );
    assert!(worst <= 1e-12, "relative drift {worst:e}");
}

/// The acceptance measurement (issue: ≤ 1e-12 over 10⁵ steps with thousands of splits/merges):
/// `cargo test --release -p mesomix-engine --test multiscale -- --ignored streaming --nocapture`
/// (about 15 minutes on 2 cores). W = 50, u = 0.1, 2000 time units: ≈ 2050 splits and 2000
/// merges from the stream.
#[test]
#[ignore]
fn streaming_for_1e5_steps_conserves_to_round_off() {
    let (splits, merges, worst) = streaming_conservation(50.0, 0.1, 100_000, 12);
    assert!(
        splits > 1500 && merges > 1500,
        "{splits} splits, {merges} merges"
    );
    assert!(worst <= 1e-12, "relative drift {worst:e}");
}

/// One split/merge pass planned on the state of `sim` (the rules of `sim`'s interfaces).
fn plan_now(sim: &Simulation) -> (Changes, SplitMergeReport) {
    let spec = sim.spec();
    plan(
        sim.particles(),
        &PlanContext {
            pairs: sim.pairs(),
            interfaces: &spec.interfaces,
            sim_box: &spec.sim_box,
            kernel: spec.kernel,
            eos: &spec.fluid.eos,
            temperature: spec.fluid.temperature,
            variable_h0: spec.smoothing.variable.then_some(spec.smoothing.h0),
            seed: spec.run.seed,
            step: 7,
            h_widest: mesomix_engine::multiscale::h_extent(sim.particles()).0,
            h_min: mesomix_engine::multiscale::h_extent(sim.particles()).1,
        },
    )
}

/// The total momentum after `changes` (new particles, removed ones and the velocities given to
/// kept ones) equals the momentum before, to round-off.
fn assert_momentum_kept(ps: &Particles, changes: &Changes) {
    let mut after = ps.clone();
    apply_changes(&mut after, changes);
    let scale: f64 = (0..ps.len())
        .map(|i| ps.mass[i] * ps.vel[i].iter().map(|v| v.abs()).sum::<f64>())
        .sum();
    let (p0, p1) = (ps.momentum(), after.momentum());
    for x in 0..3 {
        assert!((p1[x] - p0[x]).abs() < 1e-13 * scale, "{p0:?} → {p1:?}");
    }
    assert!((after.fluid_mass() - ps.fluid_mass()).abs() < 1e-12 * ps.fluid_mass());
}

/// A 50 × 50 × 100 box filled with one lattice of mass `m` (spacing `a`, h `h`) and one
/// interface at z = 95 with the fine side below: every coarse particle below z ≈ 90 is a split
/// candidate, every fine one above z ≈ 97 a merge candidate.
fn one_interface_box(m: f64, a_cells: [usize; 3], h: f64, paper: bool) -> Simulation {
    let mut spec = sec5(50.0, 0.0, 31);
    spec.lattices = vec![whole_box(50.0, a_cells, m, h)];
    let f = InterfaceSpec::paper(2, 95.0, true, 100.0);
    spec.interfaces = vec![if paper { f } else { f.boltzmann(32) }];
    Simulation::new(spec).unwrap()
}

/// Boltzmann placement (MODEL §8 [choice], docs/validation.md): the two daughters of each split
/// must sit within h/2 of the parent's position (their centre of mass), and their relative
/// velocity must follow the Maxwell law of two particles of mass m: each component of
/// v_j − v_k has variance 2k_BT/m. With 512 splits (1536 components) the sampling error of the
/// variance is √(2/1536) = 3.6 %; the test allows 4σ ≈ 15 %. The paper's placement gives the
/// daughters the parent's velocity (zero relative velocity) within the ball of radius h.
#[test]
fn boltzmann_splits_keep_daughters_close_and_give_them_maxwell_relative_velocities() {
    for paper in [false, true] {
        let sim = one_interface_box(200.0, [8, 8, 16], 7.5, paper);
        let ps = sim.particles();
        let (changes, report) = plan_now(&sim);
        assert_eq!(report.splits, 512, "{report:?}");
        let (mut s2, mut com2, mut n, mut worst) = (0.0, 0.0, 0.0, 0.0f64);
        for pair in changes.add.chunks(2) {
            let parent = pair[0].1[0].0;
            assert_eq!(pair[1].1[0].0, parent);
            let (a, b) = (&pair[0].0, &pair[1].0);
            let d = sim.spec().sim_box.min_image(a.pos, b.pos);
            let half = 0.5 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            worst = worst.max(half / ps.h[parent]);
            for x in 0..3 {
                s2 += (a.vel[x] - b.vel[x]).powi(2);
                com2 += (0.5 * (a.vel[x] + b.vel[x])).powi(2);
                n += 1.0;
            }
        }
        let var = s2 / n;
        let var_com = com2 / n;
        assert_momentum_kept(ps, &changes);
        eprintln!(
            "paper = {paper}: {} splits, var(v_rel) = {var:.5} (Maxwell 2k_BT/m = 0.02), \
             largest |Δr|/h = {worst:.3}, ΔU per split {:.2}",
            report.splits,
            report.energy / report.splits as f64
        );
        eprintln!("  var(v_com) = {var_com:.5} (Maxwell k_BT/M = 0.005)");
        // The daughters' centre-of-mass velocity: the parent's (paper), or drawn afresh about
        // the local flow (Boltzmann); either way Maxwell at k_BT/M here (a thermal lattice).
        assert!((var_com / 0.005 - 1.0).abs() < 0.15, "var_com = {var_com}");
        if paper {
            assert_eq!(var, 0.0);
            assert!(worst <= 1.0 + 1e-9);
        } else {
            assert!((var / 0.02 - 1.0).abs() < 0.15, "var = {var}");
            assert!(worst <= 0.5 + 1e-9, "{worst}");
        }
    }
}

/// Merges (Eq. (33)): mass, momentum and solute of each merge exact; the paper's rule puts the
/// merged particle at the members' centre of mass, the Boltzmann placement within
/// `MERGE_BALL`·h of it, chosen among 32 spots (the centre of mass one of them) ∝ exp(−ΔU/k_BT),
/// so its mean ΔU must be below that of the centre-of-mass spots. Planned on an equilibrated
/// Sec. V box (W = 25) with the interface moved into the fine region (centres 20, 30, 42: ≈ 180
/// fine particles become merge candidates; the partners do not depend on the placement, so the
/// two rules merge the same particles). Measured over 185 merges: 7.6 k_BT per merge at the
/// centres of mass, 7.2 at the chosen spots. Momentum of the whole pass exact (the Boltzmann
/// placement also moves some of it to the neighbours: `thermalize_at_birth`).
#[test]
fn merges_conserve_and_the_boltzmann_placement_stays_near_the_centre_of_mass() {
    let sim = run_for(sec5(25.0, 0.0, 3), 1500);
    let ps = sim.particles();
    let b = &sim.spec().sim_box;
    let (mut du, mut merges) = ([0.0; 2], 0);
    for center in [20.0, 30.0, 42.0] {
        for paper in [true, false] {
            let f = InterfaceSpec::paper(2, center, true, 100.0);
            let mut spec = sim.spec().clone();
            spec.interfaces = vec![if paper { f } else { f.boltzmann(32) }];
            let (changes, report) = plan(
                ps,
                &PlanContext {
                    pairs: sim.pairs(),
                    interfaces: &spec.interfaces,
                    sim_box: b,
                    kernel: spec.kernel,
                    eos: &spec.fluid.eos,
                    temperature: 1.0,
                    variable_h0: Some(1.2),
                    seed: 5,
                    step: 3,
                    h_widest: mesomix_engine::multiscale::h_extent(ps).0,
                    h_min: mesomix_engine::multiscale::h_extent(ps).1,
                },
            );
            assert!(report.merges > 20, "{report:?}");
            let mut worst = 0.0f64;
            // (Splits of the coarse particles on the new fine side have one parent each.)
            for (new, from) in changes.add.iter().filter(|(_, from)| from.len() > 1) {
                let i = from[0].0;
                let m: f64 = from.iter().map(|&(j, _)| ps.mass[j]).sum();
                assert_eq!(new.mass, m);
                let mut com = [0.0; 3];
                for &(j, w) in from {
                    assert!((w - ps.mass[j] / m).abs() < 1e-15);
                    let d = b.min_image(ps.pos[j], ps.pos[i]);
                    for x in 0..3 {
                        com[x] += w * d[x];
                    }
                }
                let s: f64 = from.iter().map(|&(j, _)| ps.mass[j] * ps.phi[j]).sum();
                assert!((new.mass * new.phi - s).abs() < 1e-12 * s);
                let d = b.min_image(
                    new.pos,
                    b.wrap(std::array::from_fn(|x| ps.pos[i][x] + com[x])),
                );
                worst = worst.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() / ps.h[i]);
            }
            assert_momentum_kept(ps, &changes);
            if paper {
                assert!(worst < 1e-9, "{worst}");
                assert!(changes.velocities.is_empty());
            } else {
                assert!(worst <= MERGE_BALL + 1e-9 && worst > 0.0, "{worst}");
            }
            du[usize::from(!paper)] += report.merge_energy;
            merges += report.merges;
        }
    }
    eprintln!(
        "Σ ΔU of {} merges: centres of mass {:.1}, Boltzmann {:.1}",
        merges / 2,
        du[0],
        du[1]
    );
    assert!(du[1] < du[0], "{du:?}");
}

/// Kinetic temperature per 5-wide bin along z (peculiar velocities about the centre of mass)
/// of the Sec. V box (W = 25) streaming at u along z, sampled every 25 steps over `steps` steps
/// after 2500; with the mean ΔU per split.
fn streaming_temperature(spec: SimSpec, u: f64, steps: u64) -> (Vec<f64>, f64) {
    let mut sim = Simulation::new_with(spec, |ps| {
        for i in 0..ps.len() {
            ps.vel[i][2] += u;
        }
    })
    .unwrap();
    for _ in 0..2500 {
        sim.step().unwrap();
    }
    let c0 = sim.counters();
    let mut t = vec![(0.0, 0.0); 20];
    for k in 0..steps {
        sim.step().unwrap();
        if k % 25 != 0 {
            continue;
        }
        let ps = sim.particles();
        let m: f64 = ps.fluid_indices().map(|i| ps.mass[i]).sum();
        let vc: [f64; 3] = std::array::from_fn(|a| {
            ps.fluid_indices()
                .map(|i| ps.mass[i] * ps.vel[i][a])
                .sum::<f64>()
                / m
        });
        for i in ps.fluid_indices() {
            let bin = ((ps.pos[i][2] / 5.0) as usize).min(19);
            let d2: f64 = (0..3).map(|a| (ps.vel[i][a] - vc[a]).powi(2)).sum();
            t[bin].0 += ps.mass[i] * d2 / 3.0;
            t[bin].1 += 1.0;
        }
    }
    let c = sim.counters();
    let du = (c.split_energy - c0.split_energy) / (c.splits - c0.splits).max(1) as f64;
    (t.iter().map(|x| x.0 / x.1).collect(), du)
}

/// The interface heating of the paper's split placement, and its removal (docs/validation.md):
/// the Sec. V box streaming at u = 0.2 through both interfaces (≈ 200 splits at z = 4.5 and 200
/// merges at z = 54.5 in 400 time units, 10× the thermal rate). The excess temperature in the
/// three bins downstream of the split interface (5 < z < 20) is measured for both placements;
/// the Boltzmann placement must cut it to under a third of the paper's (measured: paper +30 to
/// +59 %, Boltzmann +1 to +5 %; per-bin sampling error ≈ 1.5 %). About 1 minute on 2 cores:
/// `cargo test --release -p mesomix-engine --test multiscale -- --ignored heating --nocapture`.
#[test]
#[ignore]
fn interface_heating_of_the_paper_placement_and_of_the_boltzmann_one() {
    let mut excess = Vec::new();
    for paper in [true, false] {
        let spec = if paper {
            paper_rules(sec5(25.0, 0.0, 13))
        } else {
            sec5(25.0, 0.0, 13)
        };
        let (t, du) = streaming_temperature(spec, 0.2, 20_000);
        let row: Vec<String> = t.iter().map(|x| format!("{x:.3}")).collect();
        eprintln!(
            "{}: ΔU per split {du:.1} k_BT; T per bin (z = 2.5, 7.5, …): {}",
            if paper { "paper" } else { "boltzmann" },
            row.join(" ")
        );
        excess.push((t[1] + t[2] + t[3]) / 3.0 - 1.0);
    }
    assert!(excess[0] > 0.1, "the paper's placement heats: {excess:?}");
    assert!(excess[1] < excess[0] / 3.0, "{excess:?}");
}

/// Kinetic temperature Σ m v²/3 (per particle) of new particles at birth, before any dynamics:
/// merged particles and daughters of the W = 50 box with split factor `n`, started all fine (the
/// coarse region builds by merging), 5000 steps, then `steps` steps watched. Returns
/// ((T, count) merged, (T, count) daughters).
fn birth_temperature(n: u32, steps: u64) -> ((f64, f64), (f64, f64)) {
    let mut s = all_fine(50.0, n, 1);
    s.solute = None;
    let mut sim = Simulation::new(s).unwrap();
    for _ in 0..5000 {
        sim.step().unwrap();
    }
    let (mut merged, mut daughters) = ((0.0, 0.0), (0.0, 0.0));
    for _ in 0..steps {
        let first = sim.particles().next_tag();
        sim.step().unwrap();
        let ps = sim.particles();
        for i in (0..ps.len()).filter(|&i| ps.tag[i] >= first) {
            let t = ps.mass[i] * (0..3).map(|a| ps.vel[i][a].powi(2)).sum::<f64>() / 3.0;
            let acc = if ps.mass[i] > 100.0 {
                &mut merged
            } else {
                &mut daughters
            };
            acc.0 += t;
            acc.1 += 1.0;
        }
    }
    (
        (merged.0 / merged.1, merged.1),
        (daughters.0 / daughters.1, daughters.1),
    )
}

/// New particles must be born at the fluid's temperature (docs/validation.md, "New particles are
/// born hot"): events fire when a particle crosses into a zone, and crossing particles carry the
/// flux-weighted distribution (⟨m v_n²⟩ = 2k_BT), so without `thermalize_at_birth` merged
/// particles were born at T = 1.17 (n = 2) to 1.28 (n = 3) and daughters at 1.23–1.28. One
/// particle's T has relative sd √(2/3), so over N births the mean is within 3·0.82/√N of 1
/// (daughters of one split share their centre-of-mass velocity: N counts splits there). Measured
/// after the fix, n = 3: merged 1.01 (37), daughters 0.93 (108). About 6 minutes on 2 cores:
/// `cargo test --release -p mesomix-engine --test multiscale -- --ignored born --nocapture`.
#[test]
#[ignore]
fn new_particles_are_born_at_the_fluid_temperature() {
    for n in [3u32, 2] {
        let ((tm, nm), (td, nd)) = birth_temperature(n, 10_000);
        eprintln!("n = {n}: merged born at T = {tm:.3} ({nm}), daughters at {td:.3} ({nd})");
        assert!((tm - 1.0).abs() < 3.0 * 0.82 / nm.sqrt(), "merged {tm}");
        let splits = nd / f64::from(n);
        assert!(
            (td - 1.0).abs() < 3.0 * 0.82 / splits.sqrt(),
            "daughters {td}"
        );
    }
}

/// E = Σ ½ m v² + Σ m e(ρ) (MODEL §5: the pressure forces are −∇ of the second sum at fixed h) of
/// `sim`.
fn total_energy(sim: &Simulation) -> f64 {
    let ps = sim.particles();
    let eos = &sim.spec().fluid.eos;
    (0..ps.len())
        .map(|i| {
            let v2: f64 = ps.vel[i].iter().map(|v| v * v).sum();
            0.5 * ps.mass[i] * v2
                + ps.mass[i] * mesomix_engine::eos::specific_energy(eos, ps.rho[i])
        })
        .sum()
}

/// The change of E over 40 time units of the conservative dynamics alone (η = ζ = 0, so no
/// viscous force and no noise), from the state of `spec` after 150 time units, with the
/// interfaces' events and without; returns (ΔE with events, events, ΔE without, ΔE without after
/// the first eighth).
fn conservative_energy_change(spec: SimSpec) -> (f64, u64, f64, f64) {
    let state = run_for(spec.clone(), 7500).state();
    let run = |events: bool| {
        let mut s = spec.clone();
        s.fluid.shear_viscosity = 0.0;
        s.fluid.bulk_viscosity = 0.0;
        if !events {
            s.interfaces.clear();
        }
        let mut sim = Simulation::restore(s, state.clone()).unwrap();
        let c0 = sim.counters();
        let e0 = total_energy(&sim);
        let mut e_eighth = e0;
        for k in 0..2000 {
            sim.step().unwrap();
            if k == 249 {
                e_eighth = total_energy(&sim);
            }
        }
        let c = sim.counters();
        let events = c.splits + c.merges - c0.splits - c0.merges;
        (
            total_energy(&sim) - e0,
            total_energy(&sim) - e_eighth,
            events,
        )
    };
    let (with, _, events) = run(true);
    let (without, without_late, _) = run(false);
    (with, events, without, without_late)
}

/// Where the n = 3 coarsening-zone heat can come from (docs/validation.md, "What heats the n = 3
/// coarsening zones"): the energy the conservative dynamics gain, per event and without events.
/// With a fixed smoothing length and no events E is conserved (Verlet at Δt = 0.02: measured
/// 0.00 k_BT over the last 35 time units; asserted < 1 k_BT of the ≈ 2000 k_BT of kinetic
/// energy); events put in ≈ 62 k_BT each. With the variable h of MODEL §2 E drifts even without
/// events (the pressure forces lack the ∂h/∂r terms): measured +125 k_BT per 40 time units, and
/// ≈ 8 k_BT per event beyond that; with the grad-h force (`smoothing.grad_h`) +47 k_BT (35 after
/// the first 5 time units), the all-fine box's rate per particle; with one round of h towards its
/// fixed point per step (`smoothing.fixed_point_iterations = 1`) +10.8 (1.4 after the first 5),
/// two rounds +9.7 (0.5): the rest was the lag of h. About 11 minutes on one thread:
/// `cargo test --release -p mesomix-engine --test multiscale -- --ignored conservative
/// --nocapture`.
#[test]
#[ignore]
fn conservative_energy_of_the_multiscale_box() {
    for (variable, grad_h, rounds) in [
        (false, false, 0),
        (true, false, 0),
        (true, true, 0),
        (true, true, 1),
        (true, true, 2),
    ] {
        let mut s = all_fine(50.0, 3, 1);
        s.solute = None;
        s.smoothing.variable = variable;
        s.smoothing.grad_h = grad_h;
        s.smoothing.fixed_point_iterations = rounds;
        let (with, events, without, without_late) = conservative_energy_change(s);
        eprintln!(
            "variable h = {variable}, grad-h = {grad_h}, fixed-point rounds {rounds}: ΔE with events {with:.1} k_BT ({events} events: {:.1} each \
             beyond the change without events), without events {without:.1} k_BT ({without_late:.2} \
             after the first 5 time units)",
            (with - without) / events.max(1) as f64
        );
        if !variable {
            assert!(without_late.abs() < 1.0, "fixed h: ΔE = {without_late}");
        }
    }
}
