//! Files a run writes into its output directory.

pub use crate::files::{OutputError, create_dir, mass_label, write_atomic, write_text};
use crate::plot;
pub use crate::records::HistogramRow;
use crate::runner::RunOutcome;
use crate::summary::Summary;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Histogram rows of every group.
pub fn histogram_rows(out: &RunOutcome) -> Vec<Vec<HistogramRow>> {
    out.groups
        .iter()
        .zip(&out.predictions)
        .zip(&out.eq31)
        .map(|((g, p), &v31)| {
            let h = &g.histogram;
            let centres: Vec<f64> = (0..h.counts.len()).map(|k| h.center(k)).collect();
            let exact = p.law.density(p.lambda, &centres);
            centres
                .iter()
                .enumerate()
                .map(|(k, &phi)| HistogramRow {
                    phi,
                    count: h.counts[k],
                    density: h.density(k),
                    gaussian_eq31: (-(phi - out.phi_bar).powi(2) / (2.0 * v31)).exp()
                        / (2.0 * std::f64::consts::PI * v31).sqrt(),
                    exact: exact[k],
                })
                .collect()
        })
        .collect()
}

/// Write `summary.json`, `histogram_m<mass>.csv` per group, the histogram plot (SVG + PNG), the
/// thermodynamic log of moving runs and the profiles (`profiles/`, see
/// [`crate::profile::write_profiles`]). Returns the paths written.
pub fn write_run_outputs(
    dir: &Path,
    out: &RunOutcome,
    threads: usize,
) -> Result<Vec<PathBuf>, OutputError> {
    create_dir(dir)?;
    let mut written = Vec::new();
    let summary = Summary::new(out, threads);
    written.push(write_text(dir, "summary.json", &summary.to_json())?);
    let rows = histogram_rows(out);
    for (g, rows) in out.groups.iter().zip(&rows) {
        let mut csv = String::from("phi,count,density,gaussian_eq31,exact_law\n");
        for r in rows {
            let _ = writeln!(
                csv,
                "{:.6},{},{:.6e},{:.6e},{:.6e}",
                r.phi, r.count, r.density, r.gaussian_eq31, r.exact
            );
        }
        let name = format!("histogram_m{}.csv", mass_label(g.mass));
        written.push(write_text(dir, &name, &csv)?);
    }
    let series: Vec<plot::HistogramSeries> = out
        .groups
        .iter()
        .zip(rows)
        .map(|(g, rows)| plot::HistogramSeries {
            label: format!("m = {}", mass_label(g.mass)),
            rows,
        })
        .collect();
    let title = format!(
        "φ distribution, mean φ = {:.3} ({} scheme, exact law: {})",
        out.phi_bar, summary.scheme, summary.exact_law_entropy
    );
    for ext in ["svg", "png"] {
        let path = dir.join(format!("phi_histogram.{ext}"));
        plot::histogram_plot(&path, &title, &series).map_err(|e| OutputError {
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        written.push(path);
    }
    if out.sim.spec().run.motion == mesomix_engine::spec::Motion::Moving {
        written.extend(write_thermo(dir, &out.thermo)?);
    }
    written.extend(crate::profile::write_profiles(dir, &out.profiles)?);
    Ok(written)
}

/// Write one frame in extended XYZ (readable by OVITO and ASE; the format of
/// `trajectory.xyz`, see [`crate::trajectory::xyz_frame`]) with `comment` as its `Comment`, to
/// `dir/name`.
pub fn write_xyz_frame(
    dir: &Path,
    name: &str,
    particles: &mesomix_engine::particles::Particles,
    sim_box: &mesomix_engine::geometry::SimBox,
    comment: &str,
) -> Result<PathBuf, OutputError> {
    let extra = format!(
        "Comment=\"{}\"",
        comment.replace('"', "'").replace(['\n', '\r'], " ")
    );
    write_text(
        dir,
        name,
        &crate::trajectory::xyz_frame(particles, sim_box, &extra),
    )
}

/// Write `thermo.csv` and its plot (`thermo.svg`, `thermo.png`).
pub fn write_thermo(
    dir: &Path,
    rows: &[crate::records::ThermoRow],
) -> Result<Vec<PathBuf>, OutputError> {
    let mut csv = String::from(
        "step,time,temperature,temperature_x,temperature_y,temperature_z,pressure,density_mean,density_std,solute\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6e},{:.12e}",
            r.step,
            r.time,
            r.temperature,
            r.temperature_xyz[0],
            r.temperature_xyz[1],
            r.temperature_xyz[2],
            r.pressure,
            r.density_mean,
            r.density_std,
            r.solute
        );
    }
    let mut out = vec![write_text(dir, "thermo.csv", &csv)?];
    for ext in ["svg", "png"] {
        let path = dir.join(format!("thermo.{ext}"));
        plot::thermo_plot(&path, rows).map_err(|e| OutputError {
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        out.push(path);
    }
    Ok(out)
}
