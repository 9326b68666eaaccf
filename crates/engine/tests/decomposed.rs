//! A decomposed run (issue #18): R ranks as threads of one process (`ThreadTransport`), each
//! owning the particles of its subdomain and holding ghosts, give every particle the bits the
//! one-process run gives it — for (R, T) ∈ {1, 2, 3, 4} × {1, 2} (T worker threads per rank) and
//! with migration and list rebuilds in the window. The MPI transport carries the same buffers (`examples/mpi_exchange` in mesomix-run
//! checks it under mpirun).

use mesomix_engine::comm::ThreadTransport;
use mesomix_engine::domain::Decomposition;
use mesomix_engine::exchange::Decomposed;
use mesomix_engine::geometry::SimBox;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::particles::Particles;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;
use std::sync::Arc;

/// The paper's case 2 (MODEL §10's reference fluid at 10³ particles, h = 6 in a 50³ box), with a
/// thin skin, a long step, the lattice's planes 0.05 below the subdomain faces and a body force,
/// so that the window holds list builds, spatial sorts and particles crossing subdomain faces.
fn case2(solute: Option<SoluteIntegrator>, phi: f64) -> SimSpec {
    SimSpec {
        sim_box: SimBox::new([50.0; 3], [true; 3]),
        kernel: KernelKind::CubicSpline,
        fluid: FluidParams {
            temperature: 1.0,
            molecule_mass: 1.0,
            diffusivity: 1.0,
            shear_viscosity: 1.967,
            bulk_viscosity: 0.966,
            eos: Eos::default(),
            body_force: [0.1, 0.1, 0.2],
        },
        solute: solute.map(|_| SoluteParams {
            scheme: Scheme::Generic,
            entropy: Entropy::Binomial,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Substep { max_depth: 30 },
            antithetic: false,
        }),
        lattices: vec![LatticeSpec {
            lo: [-2.55; 3],
            hi: [47.45; 3],
            cells: [10; 3],
            mass: 100.0,
            phi,
            velocity: InitialVelocity::Thermal,
            smoothing_length: 6.0,
            alternate_mass: None,
            arrangement: Default::default(),
            wall: None,
        }],
        run: RunParams {
            motion: Motion::Moving,
            dt: 0.02,
            seed: 11,
            integrator: Integrator::default(),
            solute_integrator: solute.unwrap_or_default(),
        },
        neighbour: NeighbourParams {
            skin: 0.1,
            sort_every: 3,
        },
        walls: Default::default(),
        smoothing: Default::default(),
        interfaces: Vec::new(),
    }
}

/// `steps` steps on `ranks` thread ranks, each with a pool of `threads` worker threads; the owned
/// particles of all ranks gathered into one store, with the list builds and the particles that
/// changed rank along the way.
fn decomposed(spec: &SimSpec, ranks: usize, threads: usize, steps: u64) -> (Particles, u64, usize) {
    let d = Decomposition::for_spec(spec, ranks).unwrap();
    let out: Vec<(Vec<u8>, usize, u64, Vec<u64>)> = std::thread::scope(|s| {
        let hs: Vec<_> = ThreadTransport::group(ranks)
            .into_iter()
            .map(|t| {
                let spec = spec.clone();
                s.spawn(move || {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    pool.install(|| {
                        let comm = Arc::new(Decomposed::new(Box::new(t), d));
                        let mut sim = Simulation::new_decomposed(spec, comm).unwrap();
                        let first: Vec<u64> = sim.particles().tag[..sim.owned()].to_vec();
                        for _ in 0..steps {
                            sim.step().unwrap();
                        }
                        let owned = sim.owned();
                        let mut buf = Vec::new();
                        sim.particles()
                            .pack(&(0..owned).collect::<Vec<_>>(), &mut buf);
                        (buf, owned, sim.counters().list_builds, first)
                    })
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut all = Particles::new();
    let mut moved = 0;
    for (buf, owned, _, first) in &out {
        let mut ps = Particles::new();
        ps.unpack(buf, *owned).unwrap();
        moved += ps.tag.iter().filter(|t| !first.contains(t)).count();
        all.unpack(buf, *owned).unwrap();
    }
    (all, out[0].2, moved)
}

/// The split solute step at φ̄ = 0.01 with `edit` applied to the spec, checked as [`check`].
fn check_spec(edit: impl FnOnce(&mut SimSpec)) -> mesomix_engine::sim::Counters {
    let mut spec = case2(Some(SoluteIntegrator::Split), 0.01);
    edit(&mut spec);
    check_with(spec)
}

/// The one-process run against (R, T) ∈ {1..4} × {1, 2}; returns the one-process counters.
fn check(solute: Option<SoluteIntegrator>, phi: f64) -> mesomix_engine::sim::Counters {
    check_with(case2(solute, phi))
}

fn check_with(spec: SimSpec) -> mesomix_engine::sim::Counters {
    let steps = 150;
    let mut one = Simulation::new(spec.clone()).unwrap();
    for _ in 0..steps {
        one.step().unwrap();
    }
    let want = trajectory_hash(one.particles());
    for (ranks, threads) in (1..=4).flat_map(|r| [(r, 1), (r, 2)]) {
        let (all, builds, moved) = decomposed(&spec, ranks, threads, steps);
        assert_eq!(
            all.len(),
            one.particles().len(),
            "{ranks} ranks: particles lost"
        );
        assert_eq!(
            builds,
            one.counters().list_builds,
            "{ranks} ranks: list builds"
        );
        if ranks > 1 && spec.run.motion == Motion::Moving {
            assert!(
                moved > 0,
                "{ranks} ranks: no particle changed rank in the window"
            );
        }
        let got = trajectory_hash(&all);
        eprintln!(
            "{ranks} ranks × {threads} threads: {builds} builds, {moved} particles changed rank"
        );
        assert_eq!(
            format!("{got:016x}"),
            format!("{want:016x}"),
            "{ranks} ranks × {threads} threads ({builds} builds, {moved} particles changed rank)"
        );
        // Every field, not only those the hash reads.
        let by_tag = |ps: &Particles| {
            let mut buf = Vec::new();
            ps.pack(&ps.indices_by_tag(), &mut buf);
            buf
        };
        assert!(
            by_tag(&all) == by_tag(one.particles()),
            "{ranks} ranks: a field differs"
        );
    }
    one.counters()
}

#[test]
fn the_reference_fluid_is_the_same_on_one_to_four_ranks() {
    check(None, 0.5);
}

#[test]
fn with_groot_warren_solute_it_is_the_same_on_one_to_four_ranks() {
    check(Some(SoluteIntegrator::GrootWarren), 0.5);
}

/// The operator-split solute step at φ̄ = 0.01, where Euler–Maruyama trials leave [0, 1] and the
/// Brownian bridge refines whole steps: the decision is global, and the ghosts' φ is refreshed
/// between sub-steps.
#[test]
fn with_the_split_solute_step_and_its_bridge_it_is_the_same_on_one_to_four_ranks() {
    let c = check(Some(SoluteIntegrator::Split), 0.01);
    assert!(
        c.bridge_refinements > 0,
        "no refinement in the window: {c:?}"
    );
}

/// Fixed particles (paper Sec. IV case 1) with the split solute step near φ = 0: one list for the
/// run, ghosts' densities once, their φ before every step and between the bridge sub-steps.
#[test]
fn fixed_particles_with_the_solute_bridge_are_the_same_on_one_to_four_ranks() {
    let c = check_spec(|s| {
        s.run.motion = Motion::Fixed;
        s.run.dt = 0.05;
    });
    assert!(
        c.bridge_refinements > 0,
        "no refinement in the window: {c:?}"
    );
}

/// A variable smoothing length with the grad-h force (MODEL §2; the Sec. V box's set-up without
/// its interfaces): h follows each particle's ν, the ghosts' h come with the drift's halo, and
/// grad-h's per-particle sums ψ of the ghosts from their owners (a ghost's own list lacks its
/// ghost partners).
#[test]
fn a_variable_smoothing_length_with_grad_h_is_the_same_on_one_to_four_ranks() {
    let mut spec = case2(Some(SoluteIntegrator::Split), 0.5);
    spec.smoothing = SmoothingParams {
        variable: true,
        h0: 1.2,
        grad_h: true,
        fixed_point_iterations: 0,
    };
    check_with(spec);
}

/// The same with h iterated towards its fixed point (`smoothing.fixed_point_iterations`): each
/// round's density sums are exchanged and the ghosts take their h from their owners' ν, and the
/// list-margin test that can stop the rounds is reduced over the ranks.
#[test]
fn a_smoothing_length_at_its_fixed_point_is_the_same_on_one_to_four_ranks() {
    let mut spec = case2(Some(SoluteIntegrator::Split), 0.5);
    spec.smoothing = SmoothingParams {
        variable: true,
        h0: 1.2,
        grad_h: true,
        fixed_point_iterations: 2,
    };
    check_with(spec);
}

/// `body(comm)` on `ranks` thread ranks of `spec`'s decomposition, one worker thread each; the
/// ranks' results in rank order.
fn on_ranks<T: Send>(
    spec: &SimSpec,
    ranks: usize,
    body: impl Fn(Arc<Decomposed>) -> T + Sync,
) -> Vec<T> {
    let d = Decomposition::for_spec(spec, ranks).unwrap();
    std::thread::scope(|s| {
        let body = &body;
        let hs: Vec<_> = ThreadTransport::group(ranks)
            .into_iter()
            .map(|t| {
                s.spawn(move || {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(1)
                        .build()
                        .unwrap();
                    pool.install(|| body(Arc::new(Decomposed::new(Box::new(t), d))))
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// A state saved on R ranks (gathered in tag order on rank 0) continues on any R′ — one process
/// included — with the bits of the uninterrupted run, and a one-process state continues on R′
/// ranks: ownership and ghosts are remade from the positions of the last list build.
#[test]
fn a_state_saved_on_three_ranks_continues_on_one_two_and_four() {
    for spec in [
        case2(Some(SoluteIntegrator::Split), 0.01),
        SimSpec {
            run: RunParams {
                motion: Motion::Fixed,
                dt: 0.05,
                ..case2(None, 0.0).run
            },
            ..case2(Some(SoluteIntegrator::Split), 0.01)
        },
    ] {
        let (first, rest) = (70, 80);
        let mut one = Simulation::new(spec.clone()).unwrap();
        for _ in 0..first {
            one.step().unwrap();
        }
        let one_state = one.state();
        for _ in 0..rest {
            one.step().unwrap();
        }
        let want = trajectory_hash(one.particles());
        let saved = on_ranks(&spec, 3, |comm| {
            let mut sim = Simulation::new_decomposed(spec.clone(), comm).unwrap();
            for _ in 0..first {
                sim.step().unwrap();
            }
            sim.gather_state()
        });
        let saved = saved.into_iter().next().unwrap().expect("rank 0 gathers");
        assert_eq!(saved.particles.len(), one.particles().len());
        // One process, from the three ranks' state.
        let mut again = Simulation::restore(spec.clone(), saved.clone()).unwrap();
        for _ in 0..rest {
            again.step().unwrap();
        }
        assert_eq!(trajectory_hash(again.particles()), want, "3 ranks → 1");
        assert_eq!(again.counters(), one.counters(), "3 ranks → 1: counters");
        for (ranks, from) in [(2, &saved), (4, &saved), (3, &one_state)] {
            let got = on_ranks(&spec, ranks, |comm| {
                let mut sim =
                    Simulation::restore_decomposed(spec.clone(), from.clone(), comm).unwrap();
                for _ in 0..rest {
                    sim.step().unwrap();
                }
                (sim.gather_state(), sim.counters())
            });
            let (state, counters) = got.into_iter().next().unwrap();
            let state = state.expect("rank 0 gathers");
            assert_eq!(
                trajectory_hash(&state.particles),
                want,
                "{ranks} ranks, from {} particles",
                from.particles.len()
            );
            assert_eq!(counters, one.counters(), "{ranks} ranks: counters");
        }
    }
}

/// A run that becomes unstable on one rank stops on every rank, at the same step and with the
/// same message (that of the rank that found it), so no rank waits for the others forever.
#[test]
fn an_instability_on_one_rank_stops_every_rank_with_one_message() {
    let mut spec = case2(None, 0.5);
    spec.run.dt = 2.0;
    let mut one = Simulation::new(spec.clone()).unwrap();
    let want = (0..50).find_map(|_| one.step().err()).expect("unstable");
    let got = on_ranks(&spec, 3, |comm| {
        let mut sim = Simulation::new_decomposed(spec.clone(), comm).unwrap();
        (0..50).find_map(|_| sim.step().err().map(|e| e.to_string()))
    });
    eprintln!("one process: {want}\n3 ranks: {got:?}");
    let first = got[0].clone().expect("rank 0 stops");
    assert!(
        got.iter().all(|g| g.as_deref() == Some(first.as_str())),
        "{got:?}"
    );
    assert!(
        first.starts_with(&format!("step {}:", want.step())),
        "{first} vs {want}"
    );
}
