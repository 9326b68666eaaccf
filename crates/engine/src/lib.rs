//! # mesomix-engine
//!
//! The simulation engine of mesomix: smoothed dissipative particle dynamics (SDPD) for binary
//! mixtures after Petsev, Leal & Shell, J. Chem. Phys. 144, 084115 (2016). Equation numbers in doc
//! comments refer to `MODEL.md` (which follows the paper's numbering).
//!
//! The engine does no file I/O, printing or environment reads (ARCHITECTURE.md, invariant 1).

pub mod geometry;
pub mod kernel;
pub mod spec;
