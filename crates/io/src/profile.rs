//! Binned, time-averaged profiles along an axis (`[[profile]]`): particle count, density, φ (with
//! its standard error), velocity and smoothing length per bin, averaged over consecutive windows
//! of production time and written as `profiles/<axis>_<k>.csv`.

/// One `[[profile]]` request (validated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileSpec {
    /// Axis the bins run along (0, 1, 2 for x, y, z).
    pub axis: usize,
    /// Number of equal bins spanning the box along `axis`.
    pub bins: usize,
    /// Window length in time units; `None`: one window spanning the whole production.
    pub window: Option<f64>,
}
