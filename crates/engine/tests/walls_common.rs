/// Lattice spacing (m = 100, ρ = 0.8) and smoothing length of the paper's fine particles.
const A: f64 = 5.0;
const H: f64 = 6.0;
/// Wall thickness: four layers (20 ≥ support 12).
const WALL: f64 = 20.0;

/// A slab lattice along z over the full transverse width `w`.
fn slab(w: f64, z0: f64, z1: f64, phi: f64, wall: Option<WallSpec>) -> LatticeSpec {
    let n = |l: f64| (l / A).round() as usize;
    LatticeSpec {
        lo: [0.0, 0.0, z0],
        hi: [w, w, z1],
        cells: [n(w), n(w), n(z1 - z0)],
        mass: 100.0,
        phi,
        velocity: InitialVelocity::Zero,
        smoothing_length: H,
        alternate_mass: None,
        wall,
    }
}

/// A channel: walls z < 20 and z > 20 + l, fluid between, box w × w × (l + 40), periodic x, y.
/// The lower wall has φ = `phi_lo` and velocity 0, the upper one `phi_hi` and `u_hi`.
fn channel(w: f64, l: f64, phi_lo: f64, phi_hi: f64, u_hi: f64, motion: Motion) -> SimSpec {
    let top = WALL + l;
    let wall = |plane: f64, side: f64, u: f64| WallSpec {
        axis: 2,
        plane,
        fluid_side: side,
        velocity: [u, 0.0, 0.0],
    };
    SimSpec {
        sim_box: SimBox::new([w, w, top + WALL], [true, true, false]),
        kernel: KernelKind::CubicSpline,
        fluid: FluidParams {
            temperature: 0.0,
            molecule_mass: 1.0,
            diffusivity: 1.0,
            shear_viscosity: 1.9,
            bulk_viscosity: 0.9,
            eos: Eos::default(),
            body_force: [0.0; 3],
        },
        solute: Some(SoluteParams {
            scheme: Scheme::Paper,
            entropy: Entropy::Stirling,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Substep { max_depth: 30 },
        }),
        lattices: vec![
            slab(w, 0.0, WALL, phi_lo, Some(wall(WALL, 1.0, 0.0))),
            slab(w, WALL, top, phi_lo, None),
            slab(w, top, top + WALL, phi_hi, Some(wall(top, -1.0, u_hi))),
        ],
        run: RunParams {
            motion,
            dt: 1.0,
            equilibration_steps: 0,
            steps: 0,
            sample_every: 1,
            seed: 11,
            integrator: Integrator::default(),
            solute_integrator: SoluteIntegrator::default(),
        },
        neighbour: NeighbourParams::default(),
        walls: WallParams::default(),
        events: Vec::new(),
    }
}
