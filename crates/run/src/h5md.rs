//! H5MD trajectories (`OUT/trajectory.h5md`, HDF5; feature `h5md`), after the H5MD 1.1
//! specification (de Buyl, Colberg & Höfling, Comput. Phys. Commun. 185, 1546 (2014)).
//!
//! Layout:
//!
//! ```text
//! /h5md                      version = [1, 1]
//!   author                   name
//!   creator                  name = "mesomix", version
//! /particles/all
//!   box                      dimension = 3, boundary = ["periodic" | "none"] × 3
//!     edges                  [3] box lengths (time independent)
//!   position, velocity       step [F], time [F], value [F, N, 3]
//!   id                       step, time, value [F, N] (tag; −1 fills rows past a frame's count)
//!   species                  step, time, value [F, N] (0 fluid, 1 wall; −1 fill)
//!   mass, phi, h, density    step, time, value [F, N] (NaN fill)
//! ```
//!
//! Rows are in tag order, like `trajectory.xyz`. The particle dimension grows when a frame has
//! more particles than any before (multiscale runs), and rows past a frame's particle count hold
//! the fill values, as H5MD prescribes for a varying number of particles. The file is flushed
//! after every frame, so a run killed between frames leaves a readable file; HDF5 itself does not
//! promise that for a kill in the middle of a write (the plain-text XYZ and the per-frame VTK
//! files are the crash-proof formats).

use crate::files::OutputError;
use hdf5::types::VarLenUnicode;
use mesomix_engine::geometry::SimBox;
use mesomix_engine::particles::{Kind, Particles};
use std::path::{Path, PathBuf};

/// An HDF5 error as an [`OutputError`] naming the file.
fn err(path: &Path) -> impl Fn(hdf5::Error) -> OutputError + '_ {
    move |e| OutputError {
        path: path.to_owned(),
        source: std::io::Error::other(e.to_string()),
    }
}

/// One time-dependent H5MD element: its `step`, `time` and `value` datasets.
struct Element {
    step: hdf5::Dataset,
    time: hdf5::Dataset,
    value: hdf5::Dataset,
    /// Components per particle (3 for vectors, 0 for scalars).
    dim: usize,
}

/// Writes `trajectory.h5md` frame by frame.
pub struct H5mdWriter {
    path: PathBuf,
    file: hdf5::File,
    position: Element,
    velocity: Element,
    id: Element,
    species: Element,
    mass: Element,
    phi: Element,
    h: Element,
    density: Element,
    frames: usize,
    /// Current size of the particle dimension.
    rows: usize,
}

impl std::fmt::Debug for H5mdWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("H5mdWriter")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish()
    }
}

/// Chunk length along the particle dimension.
const CHUNK_ROWS: usize = 1024;

fn text(s: &str) -> VarLenUnicode {
    s.replace('\0', "").parse().expect("no NUL left")
}

/// A scalar string attribute `name = value` on `g`.
fn attr_text(g: &hdf5::Group, name: &str, value: &str) -> hdf5::Result<()> {
    g.new_attr::<VarLenUnicode>()
        .create(name)?
        .write_scalar(&text(value))
}

impl H5mdWriter {
    /// Create (truncate) `path` with the H5MD header and the box.
    pub fn create(path: &Path, sim_box: &SimBox) -> Result<Self, OutputError> {
        let e = err(path);
        let file = hdf5::File::create(path).map_err(&e)?;
        let h5md = file.create_group("h5md").map_err(&e)?;
        h5md.new_attr_builder()
            .with_data(&[1i32, 1])
            .create("version")
            .map_err(&e)?;
        let author = h5md.create_group("author").map_err(&e)?;
        let user = std::env::var("USER").unwrap_or_else(|_| "unknown".into());
        attr_text(&author, "name", &user).map_err(&e)?;
        let creator = h5md.create_group("creator").map_err(&e)?;
        attr_text(&creator, "name", "mesomix").map_err(&e)?;
        attr_text(&creator, "version", env!("CARGO_PKG_VERSION")).map_err(&e)?;
        let all = file
            .create_group("particles")
            .and_then(|p| p.create_group("all"))
            .map_err(&e)?;
        let bx = all.create_group("box").map_err(&e)?;
        bx.new_attr::<i32>()
            .create("dimension")
            .and_then(|a| a.write_scalar(&3i32))
            .map_err(&e)?;
        let boundary: Vec<VarLenUnicode> = sim_box
            .periodic
            .iter()
            .map(|&p| text(if p { "periodic" } else { "none" }))
            .collect();
        bx.new_attr_builder()
            .with_data(boundary.as_slice())
            .create("boundary")
            .map_err(&e)?;
        bx.new_dataset_builder()
            .with_data(&sim_box.lengths)
            .create("edges")
            .map_err(&e)?;
        let element = |name: &str, dim: usize, float: bool| -> Result<Element, OutputError> {
            let g = all.create_group(name).map_err(&e)?;
            let step = g
                .new_dataset::<i64>()
                .chunk(256)
                .shape(0..)
                .create("step")
                .map_err(&e)?;
            let time = g
                .new_dataset::<f64>()
                .chunk(256)
                .shape(0..)
                .create("time")
                .map_err(&e)?;
            let value = match (dim, float) {
                (0, true) => g
                    .new_dataset::<f64>()
                    .chunk((1, CHUNK_ROWS))
                    .shape((0.., 0..))
                    .fill_value(f64::NAN)
                    .create("value"),
                (0, false) => g
                    .new_dataset::<i64>()
                    .chunk((1, CHUNK_ROWS))
                    .shape((0.., 0..))
                    .fill_value(-1i64)
                    .create("value"),
                _ => g
                    .new_dataset::<f64>()
                    .chunk((1, CHUNK_ROWS, dim))
                    .shape((0.., 0.., dim))
                    .fill_value(f64::NAN)
                    .create("value"),
            }
            .map_err(&e)?;
            Ok(Element {
                step,
                time,
                value,
                dim,
            })
        };
        Ok(Self {
            position: element("position", 3, true)?,
            velocity: element("velocity", 3, true)?,
            id: element("id", 0, false)?,
            species: element("species", 0, false)?,
            mass: element("mass", 0, true)?,
            phi: element("phi", 0, true)?,
            h: element("h", 0, true)?,
            density: element("density", 0, true)?,
            path: path.to_owned(),
            file,
            frames: 0,
            rows: 0,
        })
    }

    /// Append the frame of `ps` at `time` after `step` steps; flushed to disk before returning.
    pub fn write_frame(&mut self, ps: &Particles, time: f64, step: u64) -> Result<(), OutputError> {
        let order = ps.indices_by_tag();
        let n = order.len();
        let f = self.frames;
        self.rows = self.rows.max(n);
        let rows = self.rows;
        let path = self.path.clone();
        let e = err(&path);
        let vec3 = |field: &[[f64; 3]]| -> Vec<f64> {
            order.iter().flat_map(|&i| field[i]).collect::<Vec<f64>>()
        };
        let scalar = |field: &[f64]| -> Vec<f64> { order.iter().map(|&i| field[i]).collect() };
        let tags: Vec<i64> = order.iter().map(|&i| ps.tag[i] as i64).collect();
        let species: Vec<i64> = order
            .iter()
            .map(|&i| i64::from(ps.kind[i] == Kind::Wall))
            .collect();
        let write_f = |el: &Element, data: &[f64]| -> hdf5::Result<()> {
            if el.dim == 0 {
                el.value.resize((f + 1, rows))?;
                let a = ndarray::ArrayView2::from_shape((1, n), data).expect("shape");
                el.value.write_slice(a, (f..f + 1, 0..n))
            } else {
                el.value.resize((f + 1, rows, el.dim))?;
                let a = ndarray::ArrayView3::from_shape((1, n, el.dim), data).expect("shape");
                el.value.write_slice(a, (f..f + 1, 0..n, ..))
            }
        };
        let write_i = |el: &Element, data: &[i64]| -> hdf5::Result<()> {
            el.value.resize((f + 1, rows))?;
            let a = ndarray::ArrayView2::from_shape((1, n), data).expect("shape");
            el.value.write_slice(a, (f..f + 1, 0..n))
        };
        write_f(&self.position, &vec3(&ps.pos)).map_err(&e)?;
        write_f(&self.velocity, &vec3(&ps.vel)).map_err(&e)?;
        write_i(&self.id, &tags).map_err(&e)?;
        write_i(&self.species, &species).map_err(&e)?;
        write_f(&self.mass, &scalar(&ps.mass)).map_err(&e)?;
        write_f(&self.phi, &scalar(&ps.phi)).map_err(&e)?;
        write_f(&self.h, &scalar(&ps.h)).map_err(&e)?;
        write_f(&self.density, &scalar(&ps.rho)).map_err(&e)?;
        for el in [
            &self.position,
            &self.velocity,
            &self.id,
            &self.species,
            &self.mass,
            &self.phi,
            &self.h,
            &self.density,
        ] {
            el.step.resize(f + 1).map_err(&e)?;
            el.step.write_slice(&[step as i64], f..f + 1).map_err(&e)?;
            el.time.resize(f + 1).map_err(&e)?;
            el.time.write_slice(&[time], f..f + 1).map_err(&e)?;
        }
        self.file.flush().map_err(&e)?;
        self.frames += 1;
        Ok(())
    }

    /// Frames written.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
