//! mesomix-io

pub mod config;
