use mesomix_engine::geometry::SimBox;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;
include!("../tests/walls_common.rs");
fn main() {
    let l = 40.0;
    let env = |k: &str, d: f64| std::env::var(k).map(|v| v.parse().unwrap()).unwrap_or(d);
    let g = env("G", 1e-2);
    let mut spec = channel(env("W", 15.0), l, 0.5, 0.5, 0.0, Motion::Moving);
    spec.solute = None;
    spec.run.dt = env("DT", 0.05);
    spec.fluid.temperature = env("T", 1.0);
    spec.fluid.eos.background_pressure = env("PB", 0.0);
    spec.walls.beta_max_velocity = env("BV", 3.0);
    spec.fluid.body_force = [g, 0.0, 0.0];
    let nu = spec.fluid.shear_viscosity / 0.8;
    let dt = spec.run.dt;
    let mut sim = Simulation::new(spec).unwrap();
    let neq = (env("TEQ", 300.0) / dt) as usize;
    let nprod = (env("TPROD", 1000.0) / dt) as usize;
    for _ in 0..neq {
        sim.step().unwrap();
    }
    let nb = 16;
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0.0; nb];
    let mut tk = vec![0.0; nb];
    for _ in 0..nprod {
        sim.step().unwrap();
        let ps = sim.particles();
        for i in ps.fluid_indices() {
            let z = ps.pos[i][2];
            let b = (((z - 20.0) / l * nb as f64).floor() as i64).clamp(0, nb as i64 - 1) as usize;
            sum[b] += ps.vel[i][0] - g / (2.0 * nu) * (z - 20.0) * (60.0 - z);
            cnt[b] += 1.0;
            tk[b] += ps.mass[i] * (ps.vel[i][1].powi(2) + ps.vel[i][2].powi(2)) / 2.0;
        }
    }
    let umax = g / (2.0 * nu) * (l / 2.0).powi(2);
    let mut worst: f64 = 0.0;
    for b in 0..nb {
        let z = 20.0 + (b as f64 + 0.5) * l / nb as f64;
        let want = g / (2.0 * nu) * (z - 20.0) * (60.0 - z);
        let u = sum[b] / cnt[b] + want;
        worst = worst.max((u - want).abs() / umax);
        println!(
            "z {z:.2} n {:.2} u {u:.5} want {want:.5} dev {:.2}% Tyz {:.3}",
            cnt[b] / nprod as f64,
            100.0 * (u - want) / umax,
            tk[b] / cnt[b]
        );
    }
    println!(
        "worst {:.2}% crossings {}",
        worst * 100.0,
        sim.counters().wall_crossings
    );
}
