use mesomix_engine::geometry::SimBox;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::particles::Kind;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;
include!("../tests/walls_common.rs");
fn main() {
    let (l, u) = (40.0, 0.1);
    let mut spec = channel(15.0, l, 0.5, 0.5, u, Motion::Moving);
    spec.solute = None;
    spec.run.dt = 0.05;
    spec.walls.beta_max_velocity = std::env::var("BV")
        .map(|v| v.parse().unwrap())
        .unwrap_or(1.5);
    spec.fluid.eos.background_pressure = std::env::var("PB")
        .map(|v| v.parse().unwrap())
        .unwrap_or(0.0);
    let mut sim = Simulation::new(spec).unwrap();
    for k in 0..12000 {
        sim.step().unwrap();
        if k % 2000 == 1999 {
            let ps = sim.particles();
            let mut rows: Vec<(f64, f64, f64)> = ps
                .fluid_indices()
                .map(|i| (ps.pos[i][2], ps.vel[i][0], ps.vel[i][2]))
                .collect();
            rows.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
            for r in rows.iter().step_by(9) {
                print!("({:.1} {:.4} {:.1e}) ", r.0, r.1, r.2);
            }
            let w: Vec<f64> = (0..ps.len())
                .filter(|&i| ps.kind[i] == Kind::Wall)
                .map(|i| ps.vel[i][0])
                .collect();
            println!(
                "\nwall vx min {:?} max {:?}",
                w.iter().cloned().fold(1e9, f64::min),
                w.iter().cloned().fold(-1e9, f64::max)
            );
        }
    }
}
