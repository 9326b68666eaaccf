//! Trajectory output: extended XYZ (`trajectory.xyz`, for OVITO and ASE) and VTK XML PolyData
//! frames (`vtk/frame_<step>.vtp`, listed with their times in `trajectory.pvd`, for ParaView).
//!
//! A [`TrajectoryWriter`] is driven by the runner's observer hook
//! ([`crate::runner::run_with_observer`]): it is shown the state after every step and writes a
//! frame when one is due (`output.xyz_every`, `output.vtk_every`, `output.trajectory_phase`).
//! It only reads the state. Every frame lists the particles in tag order, so the files do not
//! depend on the engine's storage order, and the particle count may change from frame to frame.
//!
//! Crash safety: `trajectory.xyz` is opened once and flushed after every frame, so a killed run
//! leaves whole frames (at most a partial last one); each `.vtp` is written to a temporary file
//! and renamed, and `trajectory.pvd` is rewritten the same way after every frame, so it is
//! always a valid collection of complete frames.
//!
//! Numbers are written in Rust's shortest round-trip form ([`fmt_f64`]): reading a file back
//! gives the simulation's values bit for bit.

use crate::files::{OutputError, create_dir, write_atomic};
use crate::records::Phase;
use mesomix_config::{OutputOptions, TrajectoryPhase};
use mesomix_engine::geometry::SimBox;
use mesomix_engine::particles::{Kind, Particles};
use mesomix_engine::sim::Simulation;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The `Properties=` column list of the XYZ frames.
pub const XYZ_PROPERTIES: &str =
    "species:S:1:pos:R:3:tag:I:1:mass:R:1:h:R:1:phi:R:1:vel:R:3:rho:R:1";

/// An `f64` as the shortest text that reads back to the same value: plain decimal for
/// 10⁻⁵ ≤ |x| < 10¹⁶ (and 0), otherwise with an exponent (`1.5e-7`), so that no number needs
/// hundreds of digits. `NaN`, `inf` and `-inf` as Rust writes them.
pub fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The species name of a particle kind in the XYZ files: `F` (fluid), `W` (wall).
pub fn species(kind: Kind) -> &'static str {
    match kind {
        Kind::Fluid => "F",
        Kind::Wall => "W",
    }
}

/// The XYZ comment line (without the newline): lattice, column list and pbc, then `extra`
/// (`key=value` pairs, e.g. `Time=0.5 Step=10`) if not empty.
pub fn xyz_header(sim_box: &SimBox, extra: &str) -> String {
    let [lx, ly, lz] = sim_box.lengths.map(fmt_f64);
    let pbc = sim_box
        .periodic
        .map(|p| if p { "T" } else { "F" })
        .join(" ");
    let mut s =
        format!("Lattice=\"{lx} 0 0 0 {ly} 0 0 0 {lz}\" Properties={XYZ_PROPERTIES} pbc=\"{pbc}\"");
    if !extra.is_empty() {
        s.push(' ');
        s.push_str(extra);
    }
    s
}

/// One particle's XYZ line (without the newline), in the order of [`XYZ_PROPERTIES`].
pub fn xyz_line(ps: &Particles, i: usize) -> String {
    let (r, v) = (ps.pos[i], ps.vel[i]);
    let f = fmt_f64;
    format!(
        "{} {} {} {} {} {} {} {} {} {} {} {}",
        species(ps.kind[i]),
        f(r[0]),
        f(r[1]),
        f(r[2]),
        ps.tag[i],
        f(ps.mass[i]),
        f(ps.h[i]),
        f(ps.phi[i]),
        f(v[0]),
        f(v[1]),
        f(v[2]),
        f(ps.rho[i])
    )
}

/// A whole extended-XYZ frame: the particle count, [`xyz_header`] with `extra`, and one
/// [`xyz_line`] per particle in tag order.
pub fn xyz_frame(ps: &Particles, sim_box: &SimBox, extra: &str) -> String {
    let mut t = String::with_capacity(64 + 160 * ps.len());
    let _ = writeln!(t, "{}", ps.len());
    let _ = writeln!(t, "{}", xyz_header(sim_box, extra));
    for i in ps.indices_by_tag() {
        t.push_str(&xyz_line(ps, i));
        t.push('\n');
    }
    t
}

/// The `Time=… Step=…` pairs of a trajectory frame.
pub fn time_step_pairs(time: f64, step: u64) -> String {
    format!("Time={} Step={step}", fmt_f64(time))
}

/// One VTK XML PolyData file (ASCII): the particles as points (tag order) with one vertex each,
/// point data `tag` (Int64), `kind` (Int32: 0 fluid, 1 wall), `mass`, `h`, `phi`, `rho`
/// (Float64) and `velocity` (3 × Float64), and field data `TimeValue` and `Step`.
pub fn vtp_frame(ps: &Particles, time: f64, step: u64) -> String {
    let idx = ps.indices_by_tag();
    let n = idx.len();
    let mut t = String::with_capacity(1024 + 200 * n);
    t.push_str("<?xml version=\"1.0\"?>\n");
    t.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n",
    );
    t.push_str("  <PolyData>\n    <FieldData>\n");
    let _ = writeln!(
        t,
        "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" \
         format=\"ascii\">{}</DataArray>",
        fmt_f64(time)
    );
    let _ = writeln!(
        t,
        "      <DataArray type=\"Int64\" Name=\"Step\" NumberOfTuples=\"1\" \
         format=\"ascii\">{step}</DataArray>"
    );
    t.push_str("    </FieldData>\n");
    let _ = writeln!(
        t,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    t.push_str("      <PointData Scalars=\"phi\" Vectors=\"velocity\">\n");
    let array = |t: &mut String,
                 ty: &str,
                 name: &str,
                 comps: usize,
                 body: &mut dyn FnMut(&mut String, usize)| {
        let _ = write!(t, "        <DataArray type=\"{ty}\" Name=\"{name}\"");
        if comps > 1 {
            let _ = write!(t, " NumberOfComponents=\"{comps}\"");
        }
        t.push_str(" format=\"ascii\">\n");
        for &i in &idx {
            t.push_str("          ");
            body(t, i);
            t.push('\n');
        }
        t.push_str("        </DataArray>\n");
    };
    array(&mut t, "Int64", "tag", 1, &mut |t, i| {
        let _ = write!(t, "{}", ps.tag[i]);
    });
    array(&mut t, "Int32", "kind", 1, &mut |t, i| {
        t.push(if ps.kind[i] == Kind::Wall { '1' } else { '0' });
    });
    for (name, v) in [
        ("mass", &ps.mass),
        ("h", &ps.h),
        ("phi", &ps.phi),
        ("rho", &ps.rho),
    ] {
        array(&mut t, "Float64", name, 1, &mut |t, i| {
            t.push_str(&fmt_f64(v[i]));
        });
    }
    let vec3 = |t: &mut String, a: [f64; 3]| {
        let _ = write!(t, "{} {} {}", fmt_f64(a[0]), fmt_f64(a[1]), fmt_f64(a[2]));
    };
    array(&mut t, "Float64", "velocity", 3, &mut |t, i| {
        vec3(t, ps.vel[i])
    });
    t.push_str("      </PointData>\n      <Points>\n");
    array(&mut t, "Float64", "Points", 3, &mut |t, i| {
        vec3(t, ps.pos[i])
    });
    t.push_str("      </Points>\n      <Verts>\n");
    t.push_str("        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    push_numbers(&mut t, 0..n);
    t.push_str("        </DataArray>\n");
    t.push_str("        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    push_numbers(&mut t, 1..n + 1);
    t.push_str("        </DataArray>\n      </Verts>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    t
}

/// Integers, 16 to a line.
fn push_numbers(t: &mut String, it: std::ops::Range<usize>) {
    for (k, v) in it.enumerate() {
        t.push_str(if k % 16 == 0 { "          " } else { " " });
        let _ = write!(t, "{v}");
        if k % 16 == 15 {
            t.push('\n');
        }
    }
    if !t.ends_with('\n') {
        t.push('\n');
    }
}

/// A ParaView collection (`.pvd`) listing `frames` as (time, file relative to the `.pvd`).
pub fn pvd_collection(frames: &[(f64, String)]) -> String {
    let mut t = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
         byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (time, file) in frames {
        let _ = writeln!(
            t,
            "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{file}\"/>",
            fmt_f64(*time)
        );
    }
    t.push_str("  </Collection>\n</VTKFile>\n");
    t
}

/// Which file an open handle is (device and inode on Unix), to notice that the path no longer
/// names it: frames appended to a file that was deleted (with its directory, say) would vanish
/// without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct FileIdentity(Option<(u64, u64)>);

impl FileIdentity {
    #[cfg(unix)]
    fn from_meta(m: &std::fs::Metadata) -> Self {
        use std::os::unix::fs::MetadataExt;
        Self(Some((m.dev(), m.ino())))
    }

    #[cfg(not(unix))]
    fn from_meta(_: &std::fs::Metadata) -> Self {
        Self(None)
    }

    /// The identity of an open file (unknown when its metadata cannot be read).
    fn of(file: &File) -> Self {
        file.metadata().map_or(Self(None), |m| Self::from_meta(&m))
    }

    /// `Ok` if `path` still names this file; an error saying what happened otherwise.
    fn still_at(&self, path: &Path) -> std::io::Result<()> {
        if self.0.is_none() {
            return Ok(());
        }
        match std::fs::metadata(path) {
            Ok(m) if Self::from_meta(&m) == *self => Ok(()),
            Ok(_) => Err(std::io::Error::other(
                "the file was replaced by another during the run",
            )),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(std::io::Error::new(
                e.kind(),
                "the file (or the output directory) was removed during the run",
            )),
            Err(e) => Err(e),
        }
    }
}

/// Writes the trajectory files of one run on their triggers; never changes the state.
#[derive(Debug)]
pub struct TrajectoryWriter {
    dir: PathBuf,
    sim_box: SimBox,
    xyz_every: u64,
    vtk_every: u64,
    phase: TrajectoryPhase,
    /// `trajectory.xyz`, open for appending frames (when `xyz_every > 0`).
    xyz: Option<(PathBuf, BufWriter<File>, FileIdentity)>,
    xyz_frames: u64,
    /// The VTK frames written so far: (time, path relative to `dir`).
    vtk_frames: Vec<(f64, String)>,
    /// Steps between H5MD frames (0: none; config validation refuses > 0 without the feature).
    h5md_every: u64,
    /// `trajectory.h5md` (feature `h5md`, when `h5md_every > 0`).
    #[cfg(feature = "h5md")]
    h5md: Option<crate::h5md::H5mdWriter>,
    last_step: Option<u64>,
    /// [`TrajectoryWriter::triggers_only`]: writes nothing.
    silent: bool,
}

impl TrajectoryWriter {
    /// A writer into `dir` (created if needed) with the triggers of `opts` (`xyz_every`,
    /// `vtk_every`, `trajectory_phase`). Creates (and truncates) `trajectory.xyz` and the
    /// `vtk/` directory for the formats that are on, so that an unwritable place is reported
    /// before the run starts; with both off it touches nothing.
    pub fn new(dir: &Path, opts: &OutputOptions, sim_box: &SimBox) -> Result<Self, OutputError> {
        let mut w = Self::unopened(dir, opts, sim_box, false);
        if w.is_active() {
            create_dir(dir)?;
        }
        #[cfg(feature = "h5md")]
        if w.h5md_every > 0 {
            w.h5md = Some(crate::h5md::H5mdWriter::create(
                &dir.join("trajectory.h5md"),
                sim_box,
            )?);
        }
        if w.xyz_every > 0 {
            let path = dir.join("trajectory.xyz");
            let file = File::create(&path).map_err(|source| OutputError {
                path: path.clone(),
                source,
            })?;
            let id = FileIdentity::of(&file);
            w.xyz = Some((path, BufWriter::new(file), id));
        }
        if w.vtk_every > 0 {
            create_dir(&dir.join("vtk"))?;
            w.write_pvd()?;
        }
        Ok(w)
    }

    /// A writer that knows the triggers of `opts` and writes nothing (the ranks of a decomposed
    /// run other than 0 ask it when frames are due, to gather the particles on rank 0 then).
    pub fn triggers_only(opts: &OutputOptions) -> Self {
        Self::unopened(Path::new(""), opts, &SimBox::new([1.0; 3], [true; 3]), true)
    }

    /// A writer with the triggers of `opts` and no file open yet.
    fn unopened(dir: &Path, opts: &OutputOptions, sim_box: &SimBox, silent: bool) -> Self {
        Self {
            dir: dir.to_owned(),
            sim_box: *sim_box,
            xyz_every: opts.xyz_every,
            vtk_every: opts.vtk_every,
            phase: opts.trajectory_phase,
            xyz: None,
            xyz_frames: 0,
            vtk_frames: Vec::new(),
            h5md_every: opts.h5md_every,
            #[cfg(feature = "h5md")]
            h5md: None,
            last_step: None,
            silent,
        }
    }

    /// Whether a writer with these options writes anything at all.
    pub fn is_active(&self) -> bool {
        self.xyz_every > 0 || self.vtk_every > 0 || self.h5md_every > 0
    }

    /// Write the frames due for the state `sim` after `step` steps (counted from the start of
    /// the run), whose phase is `phase` (the runner's: `Production` from step
    /// `equilibration_steps` on). A frame is due when `step` is a multiple of the format's
    /// `every` and the phase is allowed by `trajectory_phase`; a step seen twice is written once.
    /// Returns whether anything was written.
    pub fn maybe_write(
        &mut self,
        sim: &Simulation,
        step: u64,
        phase: Phase,
    ) -> Result<bool, OutputError> {
        if !self.due(step, phase) {
            return Ok(false);
        }
        self.write_frame(sim.particles(), sim.time(), step)?;
        Ok(true)
    }

    /// Whether a frame is due after `step` steps in `phase` (the rule of
    /// [`TrajectoryWriter::maybe_write`]): a decomposed run gathers the particles only then.
    pub fn due(&self, step: u64, phase: Phase) -> bool {
        let allowed = match self.phase {
            TrajectoryPhase::All => true,
            TrajectoryPhase::Production => phase == Phase::Production,
        };
        let due = |every: u64| every > 0 && step.is_multiple_of(every);
        allowed
            && self.last_step != Some(step)
            && (due(self.xyz_every) || due(self.vtk_every) || due(self.h5md_every))
    }

    /// Write the frames due after `step` steps (see [`TrajectoryWriter::due`]) of the particles
    /// `ps` (the whole system, any storage order: frames list particles in tag order) at `time`.
    pub fn write_frame(&mut self, ps: &Particles, time: f64, step: u64) -> Result<(), OutputError> {
        let due = |every: u64| every > 0 && step.is_multiple_of(every);
        let (xyz, vtk, h5md) = (
            due(self.xyz_every),
            due(self.vtk_every),
            due(self.h5md_every),
        );
        self.last_step = Some(step);
        if self.silent {
            return Ok(());
        }
        if xyz {
            self.write_xyz(ps, time, step)?;
        }
        if vtk {
            self.write_vtk(ps, time, step)?;
        }
        #[cfg(feature = "h5md")]
        if let (true, Some(w)) = (h5md, self.h5md.as_mut()) {
            w.write_frame(ps, time, step)?;
        }
        #[cfg(not(feature = "h5md"))]
        let _ = h5md;
        Ok(())
    }

    fn write_xyz(&mut self, ps: &Particles, time: f64, step: u64) -> Result<(), OutputError> {
        let Some((path, w, id)) = &mut self.xyz else {
            return Ok(());
        };
        let text = xyz_frame(ps, &self.sim_box, &time_step_pairs(time, step));
        id.still_at(path)
            .and_then(|()| w.write_all(text.as_bytes()))
            .and_then(|()| w.flush())
            .map_err(|source| OutputError {
                path: path.clone(),
                source,
            })?;
        self.xyz_frames += 1;
        Ok(())
    }

    fn write_vtk(&mut self, ps: &Particles, time: f64, step: u64) -> Result<(), OutputError> {
        let rel = format!("vtk/frame_{step}.vtp");
        write_atomic(&self.dir.join(&rel), vtp_frame(ps, time, step).as_bytes())?;
        self.vtk_frames.push((time, rel));
        self.write_pvd()
    }

    fn write_pvd(&self) -> Result<(), OutputError> {
        write_atomic(
            &self.dir.join("trajectory.pvd"),
            pvd_collection(&self.vtk_frames).as_bytes(),
        )
    }

    /// Frames written so far: (XYZ, VTK).
    pub fn frames(&self) -> (u64, usize) {
        (self.xyz_frames, self.vtk_frames.len())
    }

    /// H5MD frames written so far (0 without the `h5md` feature).
    pub fn h5md_frames(&self) -> usize {
        #[cfg(feature = "h5md")]
        {
            self.h5md.as_ref().map_or(0, |w| w.frames())
        }
        #[cfg(not(feature = "h5md"))]
        {
            0
        }
    }

    /// Flush and close; returns the files written (`trajectory.xyz`, `trajectory.pvd`, then the
    /// `.vtp` frames in order).
    pub fn finish(mut self) -> Result<Vec<PathBuf>, OutputError> {
        let mut files = Vec::new();
        if self.silent {
            return Ok(files);
        }
        if let Some((path, mut w, _)) = self.xyz.take() {
            w.flush().map_err(|source| OutputError {
                path: path.clone(),
                source,
            })?;
            files.push(path);
        }
        if self.vtk_every > 0 {
            files.push(self.dir.join("trajectory.pvd"));
            files.extend(self.vtk_frames.iter().map(|(_, f)| self.dir.join(f)));
        }
        #[cfg(feature = "h5md")]
        if let Some(w) = self.h5md.take() {
            files.push(w.path().to_owned());
        }
        Ok(files)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mesomix_engine::particles::NewParticle;

    fn two() -> Particles {
        let mut ps = Particles::new();
        for (kind, x) in [(Kind::Wall, 0.1), (Kind::Fluid, 1.0 / 3.0)] {
            ps.push(NewParticle {
                kind,
                pos: [x, 2.5, 1e-7],
                vel: [-0.25, 0.0, 1e20],
                mass: 25.0,
                phi: 0.1 + 0.2,
                h: 3.75,
                group: 0,
            });
        }
        ps.rho = vec![0.8, 0.8000000000000002];
        ps
    }

    #[test]
    fn floats_round_trip_and_stay_short() {
        for x in [
            0.1 + 0.2,
            1.0 / 3.0,
            25.0,
            -0.0,
            1e-7,
            -3.2e-300,
            1e20,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
        ] {
            let s = fmt_f64(x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
            assert!(s.len() <= 24, "{s}");
        }
        assert_eq!(fmt_f64(25.0), "25");
        assert_eq!(fmt_f64(1e-7), "1e-7");
        assert_eq!(fmt_f64(0.5), "0.5");
    }

    #[test]
    fn xyz_header_and_lines_have_the_documented_format() {
        let b = SimBox::new([25.0, 25.0, 80.5], [true, true, false]);
        let mut ps = two();
        // Storage order differs from tag order: the frame is in tag order.
        ps.permute(&[1, 0]);
        let text = xyz_frame(&ps, &b, &time_step_pairs(0.5, 10));
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[0], "2");
        assert_eq!(
            lines[1],
            "Lattice=\"25 0 0 0 25 0 0 0 80.5\" \
             Properties=species:S:1:pos:R:3:tag:I:1:mass:R:1:h:R:1:phi:R:1:vel:R:3:rho:R:1 \
             pbc=\"T T F\" Time=0.5 Step=10"
        );
        assert_eq!(
            lines[2],
            "W 0.1 2.5 1e-7 0 25 3.75 0.30000000000000004 -0.25 0 1e20 0.8"
        );
        assert_eq!(
            lines[3],
            "F 0.3333333333333333 2.5 1e-7 1 25 3.75 0.30000000000000004 -0.25 0 1e20 \
             0.8000000000000002"
        );
        // Columns: species + 3 + 1 + 1 + 1 + 1 + 3 + 1.
        let cols: usize = XYZ_PROPERTIES
            .split(':')
            .collect::<Vec<_>>()
            .chunks(3)
            .map(|c| c[2].parse::<usize>().unwrap())
            .sum();
        assert_eq!(cols, 12);
        assert!(lines[2..].iter().all(|l| l.split(' ').count() == cols));
        let empty = xyz_frame(&Particles::new(), &b, "");
        assert_eq!(empty.lines().count(), 2);
        assert!(empty.lines().nth(1).unwrap().ends_with("pbc=\"T T F\""));
    }

    #[test]
    fn vtp_and_pvd_are_well_formed() {
        let v = vtp_frame(&two(), 1.5, 30);
        assert!(v.contains("NumberOfPoints=\"2\" NumberOfVerts=\"2\""));
        assert!(v.contains("Name=\"tag\" format=\"ascii\">\n          0\n          1\n"));
        assert!(v.contains("Name=\"kind\" format=\"ascii\">\n          1\n          0\n"));
        assert!(v.contains("format=\"ascii\">1.5</DataArray>"));
        assert!(v.contains("Name=\"offsets\" format=\"ascii\">\n          1 2\n"));
        assert_eq!(
            v.matches("<DataArray").count(),
            v.matches("</DataArray>").count()
        );
        let p = pvd_collection(&[
            (0.0, "vtk/frame_0.vtp".into()),
            (0.25, "vtk/frame_5.vtp".into()),
        ]);
        assert!(p.contains(
            "<DataSet timestep=\"0.25\" group=\"\" part=\"0\" file=\"vtk/frame_5.vtp\"/>"
        ));
        let empty = vtp_frame(&Particles::new(), 0.0, 0);
        assert!(empty.contains("NumberOfPoints=\"0\""));
    }
}
