//! What the runner does beside the physics: the run plan (`run.equilibration_steps`,
//! `run.steps`, `run.sample_every`, `[[event]]`) and what a run writes (`[output]`,
//! `[[profile]]`) — plain validated records (a leaf module). The engine's `SimSpec` holds only
//! the physics and stays as loaded; events change the simulation through
//! `Simulation::apply`.

use mesomix_engine::spec::Action;

/// The run's schedule: how long, how often sampled, what changes when.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunPlan {
    /// Steps run before sampling starts (`run.equilibration_steps`).
    pub equilibration_steps: u64,
    /// Production steps, sampled (`run.steps`).
    pub steps: u64,
    /// Sample every this many production steps (`run.sample_every`).
    pub sample_every: u64,
    /// Changes scheduled during the run (`[[event]]`), in input order.
    pub events: Vec<Event>,
}

impl RunPlan {
    /// Equilibration and production together.
    pub fn total_steps(&self) -> u64 {
        self.equilibration_steps + self.steps
    }
}

/// When an [`Event`] fires.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventTime {
    /// Before step `n` (counted from the start of the run, equilibration included).
    Step(u64),
    /// Before the first step whose start time is at or after `t` (t = 0 at the start of the run).
    Time(f64),
}

/// A scheduled change of values during a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// When.
    pub at: EventTime,
    /// What (applied in order).
    pub actions: Vec<Action>,
}

/// What a run writes.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputOptions {
    /// Number of bins of the φ histograms (`output.histogram_bins`, default 60).
    pub histogram_bins: usize,
    /// Binned time-averaged profiles (`[[profile]]`), in input order.
    pub profiles: Vec<ProfileSpec>,
    /// Steps between frames of `trajectory.xyz` (`output.xyz_every`; 0, the default: none).
    pub xyz_every: u64,
    /// Steps between VTK frames `vtk/frame_<step>.vtp` (`output.vtk_every`; 0, the default:
    /// none).
    pub vtk_every: u64,
    /// Steps between frames of `trajectory.h5md` (`output.h5md_every`; 0, the default: none;
    /// needs the `h5md` feature).
    pub h5md_every: u64,
    /// Which states the trajectory writers see (`output.trajectory_phase`).
    pub trajectory_phase: TrajectoryPhase,
    /// Steps between checkpoints `checkpoint.mmx` (`output.checkpoint_every`; 0, the default:
    /// only at the end and on Ctrl-C / SIGTERM).
    pub checkpoint_every: u64,
}

/// When trajectory frames are written (`output.trajectory_phase`); frames fall on the steps
/// that are multiples of `xyz_every` (`vtk_every`), counted from the start of the run.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum TrajectoryPhase {
    /// Only production states: after `equilibration_steps` steps and later (the default).
    #[default]
    Production,
    /// Every state from the initial one (step 0), equilibration included.
    All,
}

impl Default for OutputOptions {
    fn default() -> Self {
        Self {
            histogram_bins: 60,
            profiles: Vec::new(),
            xyz_every: 0,
            checkpoint_every: 0,
            h5md_every: 0,
            vtk_every: 0,
            trajectory_phase: TrajectoryPhase::Production,
        }
    }
}

/// One `[[profile]]` request (validated).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileSpec {
    /// Axis the bins run along (0, 1, 2 for x, y, z).
    pub axis: usize,
    /// Number of equal bins spanning the box along `axis`.
    pub bins: usize,
    /// Window length in time units; `None`: one window spanning the whole production.
    pub window: Option<f64>,
}
