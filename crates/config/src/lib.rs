//! The configuration layer: TOML text plus command-line overrides → a validated
//! [`SimSpec`] and [`OutputOptions`], with every problem reported at once.
//!
//! The pipeline is
//! 1. parse the text with `toml` into a tree whose values carry their byte spans (a syntax error
//!    stops here, as one [`Problem`]);
//! 2. apply the overrides ([`parse_overrides`]) to that tree;
//! 3. read every section against the key table (one definition of each key: type, default,
//!    allowed range, documentation — also rendered by [`reference_markdown`] into
//!    `docs/config.md`), recording unknown keys (with their dotted path, also inside sub-tables
//!    such as `[fluid.eos]` and the inline `run.integrator = { … }`), wrong types and
//!    out-of-range values;
//! 4. cross-check the keys (lattices inside the box and disjoint, kernel support within the
//!    periodic box, sampling within the run; for moving particles a real pair noise,
//!    5η/3 − ζ ≥ 0, and a neighbour-list cutoff within the periodic box; thermal velocities only
//!    for moving particles; walls, events and profiles; a variable smoothing length and
//!    resolution interfaces: moving particles, zones inside the box and apart, every fluid mass
//!    fine or coarse) and derive defaults (smoothing length, background pressure, Tait
//!    exponent, Verlet skin, a wall's axis, plane and velocity).
//!
//! The engine only ever sees the result ([`SimSpec`]); the resolved configuration text goes into
//! the run log so that a run can be repeated exactly.
//!
//! ```
//! use mesomix_config::{load_str, parse_overrides};
//!
//! let text = r#"
//! version = 1
//! [box]
//! lengths = [25.0, 25.0, 25.0]
//! [[lattice]]
//! lo = [0.0, 0.0, 0.0]
//! hi = [25.0, 25.0, 25.0]
//! cells = [8, 8, 8]
//! mass = 25.0
//! phi = 0.25
//! [run]
//! dt = 0.01
//! steps = 1000
//! "#;
//! let overrides = parse_overrides(&["run.steps=2000".to_owned()]).unwrap();
//! let cfg = load_str(text, &overrides).unwrap();
//! assert_eq!(cfg.plan.steps, 2000);
//! assert_eq!(cfg.output.histogram_bins, 60);
//!
//! let err = load_str("version = 1\n[run]\ndt = -1\n", &[]).unwrap_err();
//! assert!(err.to_string().contains("run.dt: must be > 0, found -1"));
//! ```

mod build;
mod common;
mod events;
mod multiscale;
mod overrides;
mod plan;
mod problem;
mod reader;
mod schema;
mod suggest;
mod tree;
mod walls;

use std::path::Path;

use mesomix_engine::spec::SimSpec;

pub use overrides::{Override, parse_overrides};
pub use plan::{Event, EventTime, OutputOptions, ProfileSpec, RunPlan, TrajectoryPhase};
pub use problem::{ConfigError, Problem};
pub use schema::reference_markdown;

/// A validated run: what the engine runs, what the run writes, and the effective configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// The validated simulation specification (the physics; never changed by a run).
    pub sim: SimSpec,
    /// The run's schedule: length, sampling, events.
    pub plan: RunPlan,
    /// Output options.
    pub output: OutputOptions,
    /// The effective configuration as TOML text, after overrides, with every default and
    /// derived value written out (for the run log; loading it gives the same run).
    pub resolved: String,
}

/// Load a configuration from TOML text, applying `overrides` (in order) before validation.
///
/// Returns every problem found, in source order (problems without a location last).
pub fn load_str(text: &str, overrides: &[Override]) -> Result<RunConfig, ConfigError> {
    let mut root = match tree::parse_document(text) {
        Ok(root) => root,
        Err(e) => {
            let message = e.message().trim().to_owned();
            let mut p = Problem::new("(syntax)", format!("invalid TOML: {message}"))
                .with_span(e.span())
                .with_help("see https://toml.io for the syntax");
            p.line_col = p
                .span
                .as_ref()
                .and_then(|s| problem::line_col(text, s.start));
            return Err(ConfigError { problems: vec![p] });
        }
    };
    let mut ctx = reader::Ctx::default();
    overrides::apply(&mut root, overrides, &mut ctx.problems);
    match build::build(&root, &mut ctx) {
        Some((sim, plan, output, resolved)) if ctx.problems.is_empty() => Ok(RunConfig {
            sim,
            plan,
            output,
            resolved,
        }),
        _ => {
            let mut problems = ctx.problems;
            if problems.is_empty() {
                problems.push(Problem::new(
                    "(config)",
                    "the configuration could not be validated",
                ));
            }
            for p in &mut problems {
                p.line_col = p
                    .span
                    .as_ref()
                    .and_then(|s| problem::line_col(text, s.start));
            }
            problems.sort_by_key(|p| p.span.as_ref().map_or(usize::MAX, |s| s.start));
            Err(ConfigError { problems })
        }
    }
}

/// Load a configuration file (see [`load_str`]); a file that cannot be read is reported as a
/// problem too.
pub fn load_file(path: &Path, overrides: &[Override]) -> Result<RunConfig, ConfigError> {
    match std::fs::read_to_string(path) {
        Ok(text) => load_str(&text, overrides),
        Err(e) => Err(ConfigError {
            problems: vec![
                Problem::new(
                    path.display().to_string(),
                    format!("cannot read the configuration file: {e}"),
                )
                .with_help("check the path and its permissions"),
            ],
        }),
    }
}
