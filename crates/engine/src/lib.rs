//! # mesomix-engine
//!
//! The simulation engine of mesomix: smoothed dissipative particle dynamics (SDPD) for binary
//! mixtures after Petsev, Leal & Shell, J. Chem. Phys. 144, 084115 (2016). Equation numbers in doc
//! comments refer to `MODEL.md` (which follows the paper's numbering).
//!
//! The engine does no file I/O, printing or environment reads (ARCHITECTURE.md, invariant 1).
//!
//! Layout: state (`particles`, `geometry`), neighbour search (`neighbour`, `sweep`), physics
//! (`kernel`, `density`, `eos`, `entropy`, `mobility`, `diffusion`, `momentum`), noise (`noise`), run-time instruction-set selection (`simd`), time stepping
//! (`integrate`, `sim`, and its stability limits `time_step`), set-up (`setup`, `spec`) and analysis (`stats`, `theory`, `hash`).

pub mod comm;
pub mod density;
pub mod diffusion;
pub mod domain;
pub mod entropy;
pub mod eos;
pub mod exact;
pub mod exchange;
pub mod geometry;
pub mod grad_h;
pub mod hash;
pub mod integrate;
pub mod kernel;
pub mod memory;
pub mod mobility;
pub mod momentum;
pub mod multiscale;
pub mod neighbour;
pub mod noise;
pub mod particles;
pub mod setup;
pub mod sim;
pub mod simd;
pub mod spec;
pub mod stats;
pub mod sweep;
pub mod testing;
pub mod theory;
pub mod time_step;
pub mod walls;
