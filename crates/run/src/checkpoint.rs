//! Checkpoints: the full state of a run, to continue it bit for bit (`mesomix run FILE --restart
//! OUT/checkpoint.mmx`).
//!
//! # File format (version 5)
//!
//! ```text
//! offset  size  content
//! 0       8     magic  b"MESOMIX\x1a"
//! 8       4     format version, u32 little-endian (5)
//! 12      8     body length in bytes, u64 little-endian
//! 20      8     FNV-1a 64 of the body, u64 little-endian
//! 28      …     body: a `Body` in postcard's wire format (serde data model; f64 as their
//!               8 IEEE-754 bytes, little-endian, so values round-trip bit for bit)
//! ```
//!
//! The body holds the program version that wrote it, the resolved configuration text (to refuse a
//! restart whose physics differs), the engine's state and the runner's [`RunState`]. The engine's
//! state travels in transfer types of this module, not as the engine's own types (which do not
//! serialise themselves): the particles as the store's packed record
//! (`Particles::pack`, with the field names, so a file from a store with other fields is refused
//! by name), the counters and the integrator's memory as plain structs. A change to any of these
//! bumps [`FORMAT_VERSION`]. Version 3 files (mesomix before the transfer types: the engine's
//! types in serde's derived form) are still read; other versions are refused with a message rather
//! than misread.
//!
//! Files are written atomically: to `NAME.tmp` in the same directory, flushed to disk, then renamed
//! over `NAME` (and the directory synced), so a run killed at any moment leaves either the previous
//! complete checkpoint or the new one, never a torn file.

use crate::state::{RunState, ThermoSeries};
use mesomix_engine::particles::Particles;
use mesomix_engine::sim::{Counters, FlowState, SimState, SimStateRef};
use serde::{Deserialize, Serialize};
use std::hash::Hasher;
use std::io::Write;
use std::path::{Path, PathBuf};

/// First bytes of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"MESOMIX\x1a";
/// Version of the layout described in the module docs (2: the split energy counter of MODEL §8;
/// 4: the transfer types; 5: the thermodynamic series of the production samples,
/// `RunState::series`, at the end of the body).
pub const FORMAT_VERSION: u32 = 5;
/// Header size in bytes.
const HEADER: usize = 28;
/// The file name runs write into their output directory.
pub const FILE_NAME: &str = "checkpoint.mmx";

/// Everything a checkpoint holds.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// `mesomix` version that wrote it (informational).
    pub program_version: String,
    /// The resolved configuration of the run that wrote it (`config.resolved.toml`).
    pub resolved_config: String,
    /// Steps done (equilibration included) when it was written.
    pub step: u64,
    /// The engine's state.
    pub sim: SimState,
    /// The runner's accumulators (statistics, profiles, thermo log, events).
    pub run: RunState,
}

/// Why a checkpoint could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File-system error.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Not a checkpoint, truncated, or corrupted.
    #[error("{path} is not a valid mesomix checkpoint: {why}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

/// FNV-1a 64 of `bytes`.
fn checksum(bytes: &[u8]) -> u64 {
    let mut h = fnv::FnvHasher::default();
    h.write(bytes);
    h.finish()
}

/// The body of a version-5 file (version 4 without the runner's `series` at the very end).
#[derive(Serialize, Deserialize)]
struct Body {
    program_version: String,
    resolved_config: String,
    step: u64,
    particles: PackedParticles,
    counters: CountersV4,
    solute_through_walls: f64,
    flow: Option<FlowV4>,
    run: RunState,
}

/// The particle store as its packed record (`Particles::pack` of every particle in storage
/// order) with the names of its fields.
#[derive(Serialize, Deserialize)]
struct PackedParticles {
    fields: Vec<String>,
    count: u64,
    next_tag: u64,
    bytes: Vec<u8>,
}

/// `Counters` as plain data (version 3 and 4 alike).
#[derive(Serialize, Deserialize)]
struct CountersV4 {
    steps: u64,
    phi_out_of_bounds: u64,
    bridge_refinements: u64,
    list_builds: u64,
    wall_crossings: u64,
    splits: u64,
    merges: u64,
    split_clips: u64,
    merge_waits: u64,
    split_energy: f64,
    merge_energy: f64,
}

/// `FlowState` as plain data (the accelerations and rates are the particles' fields).
#[derive(Serialize, Deserialize)]
struct FlowV4 {
    wall_rate: f64,
    ref_pos: Vec<[f64; 3]>,
    ref_h: Vec<f64>,
    builds_since_sort: u64,
}

impl From<&Counters> for CountersV4 {
    fn from(c: &Counters) -> Self {
        Self {
            steps: c.steps,
            phi_out_of_bounds: c.phi_out_of_bounds,
            bridge_refinements: c.bridge_refinements,
            list_builds: c.list_builds,
            wall_crossings: c.wall_crossings,
            splits: c.splits,
            merges: c.merges,
            split_clips: c.split_clips,
            merge_waits: c.merge_waits,
            split_energy: c.split_energy,
            merge_energy: c.merge_energy,
        }
    }
}

impl From<CountersV4> for Counters {
    fn from(c: CountersV4) -> Self {
        Self {
            steps: c.steps,
            phi_out_of_bounds: c.phi_out_of_bounds,
            bridge_refinements: c.bridge_refinements,
            list_builds: c.list_builds,
            wall_crossings: c.wall_crossings,
            splits: c.splits,
            merges: c.merges,
            split_clips: c.split_clips,
            merge_waits: c.merge_waits,
            split_energy: c.split_energy,
            merge_energy: c.merge_energy,
        }
    }
}

impl From<&FlowState> for FlowV4 {
    fn from(f: &FlowState) -> Self {
        Self {
            wall_rate: f.wall_rate,
            ref_pos: f.ref_pos.clone(),
            ref_h: f.ref_h.clone(),
            builds_since_sort: f.builds_since_sort,
        }
    }
}

impl From<FlowV4> for FlowState {
    fn from(f: FlowV4) -> Self {
        Self {
            wall_rate: f.wall_rate,
            ref_pos: f.ref_pos,
            ref_h: f.ref_h,
            builds_since_sort: f.builds_since_sort,
        }
    }
}

impl Body {
    /// The body as one value (the reference the streamed [`write_body`] is tested against).
    #[cfg(test)]
    fn from_checkpoint(c: &Checkpoint) -> Self {
        let ps = &c.sim.particles;
        // (Not the transient predictions of the drift: the next step makes them afresh.)
        let fields = Particles::persistent_fields();
        let mut bytes = Vec::with_capacity(ps.len() * Particles::packed_size_of(&fields));
        ps.pack_fields(&fields, &(0..ps.len()).collect::<Vec<_>>(), &mut bytes);
        Self {
            program_version: c.program_version.clone(),
            resolved_config: c.resolved_config.clone(),
            step: c.step,
            particles: PackedParticles {
                fields: fields.iter().map(|&f| f.to_owned()).collect(),
                count: ps.len() as u64,
                next_tag: ps.next_tag(),
                bytes,
            },
            counters: (&c.sim.counters).into(),
            solute_through_walls: c.sim.solute_through_walls,
            flow: c.sim.flow.as_ref().map(FlowV4::from),
            run: c.run.clone(),
        }
    }

    fn into_checkpoint(self) -> Result<Checkpoint, String> {
        let p = self.particles;
        let fields = Particles::persistent_fields();
        if p.fields != fields {
            return Err(format!(
                "its particles have the fields {:?}, this mesomix's have {fields:?}",
                p.fields
            ));
        }
        let mut particles = Particles::new();
        particles
            .unpack_fields(&fields, &p.bytes, p.count as usize)
            .map_err(|e| format!("its particles: {e}"))?;
        // The predictions as a new particle has them (the next drift makes them afresh).
        particles.vel_pred.clone_from(&particles.vel);
        particles.phi_pred.clone_from(&particles.phi);
        particles.set_next_tag(p.next_tag);
        Ok(Checkpoint {
            program_version: self.program_version,
            resolved_config: self.resolved_config,
            step: self.step,
            sim: SimState {
                particles,
                counters: self.counters.into(),
                solute_through_walls: self.solute_through_walls,
                flow: self.flow.map(FlowState::from),
            },
            run: self.run,
        })
    }
}

/// Version 3: the engine's types in serde's derived form (field order as declared then).
mod v3 {
    use super::CountersV4;
    use crate::state::RunState;
    use mesomix_engine::particles::{Kind, NewParticle, Particles};
    use serde::Deserialize;

    #[derive(Deserialize)]
    enum KindV3 {
        Fluid,
        Wall,
    }

    #[derive(Deserialize)]
    struct ParticlesV3 {
        tag: Vec<u64>,
        kind: Vec<KindV3>,
        pos: Vec<[f64; 3]>,
        vel: Vec<[f64; 3]>,
        mass: Vec<f64>,
        phi: Vec<f64>,
        h: Vec<f64>,
        rho: Vec<f64>,
        nu: Vec<f64>,
        group: Vec<u32>,
        next_tag: u64,
    }

    /// The integrator's memory, a and R per particle included.
    #[derive(Deserialize)]
    struct FlowV3 {
        acc: Vec<[f64; 3]>,
        rate: Vec<f64>,
        wall_rate: f64,
        ref_pos: Vec<[f64; 3]>,
        ref_h: Vec<f64>,
        builds_since_sort: u64,
    }

    #[derive(Deserialize)]
    struct SimStateV3 {
        particles: ParticlesV3,
        counters: CountersV4,
        solute_through_walls: f64,
        flow: Option<FlowV3>,
    }

    /// The body of a version-3 file.
    #[derive(Deserialize)]
    pub(super) struct BodyV3 {
        program_version: String,
        resolved_config: String,
        step: u64,
        sim: SimStateV3,
        run: RunState,
    }

    impl BodyV3 {
        /// The same state as a version-4 body.
        pub(super) fn upgrade(self) -> Result<super::Checkpoint, String> {
            let p = self.sim.particles;
            let n = p.tag.len();
            let lens = [
                p.kind.len(),
                p.pos.len(),
                p.vel.len(),
                p.mass.len(),
                p.phi.len(),
                p.h.len(),
                p.rho.len(),
                p.nu.len(),
                p.group.len(),
            ];
            if lens.iter().any(|&l| l != n) {
                return Err(format!(
                    "particle fields of unequal length ({n} tags, {lens:?})"
                ));
            }
            // Rebuild the store through its own API, then restore the saved tags, densities and
            // numbering (push gives fresh tags and zero densities).
            let mut ps = Particles::new();
            for i in 0..n {
                ps.push(NewParticle {
                    kind: match p.kind[i] {
                        KindV3::Fluid => Kind::Fluid,
                        KindV3::Wall => Kind::Wall,
                    },
                    pos: p.pos[i],
                    vel: p.vel[i],
                    mass: p.mass[i],
                    phi: p.phi[i],
                    h: p.h[i],
                    group: p.group[i],
                });
            }
            ps.tag = p.tag;
            ps.rho = p.rho;
            ps.nu = p.nu;
            ps.set_next_tag(p.next_tag);
            let flow = match self.sim.flow {
                Some(f) => {
                    if f.acc.len() != n || f.rate.len() != n {
                        return Err(format!(
                            "integrator arrays of length {} and {} for {n} particles",
                            f.acc.len(),
                            f.rate.len()
                        ));
                    }
                    ps.acc = f.acc;
                    ps.rate = f.rate;
                    Some(mesomix_engine::sim::FlowState {
                        wall_rate: f.wall_rate,
                        ref_pos: f.ref_pos,
                        ref_h: f.ref_h,
                        builds_since_sort: f.builds_since_sort,
                    })
                }
                None => None,
            };
            Ok(super::Checkpoint {
                program_version: self.program_version,
                resolved_config: self.resolved_config,
                step: self.step,
                sim: mesomix_engine::sim::SimState {
                    particles: ps,
                    counters: self.sim.counters.into(),
                    solute_through_walls: self.sim.solute_through_walls,
                    flow,
                },
                run: self.run,
            })
        }
    }
}

/// A [`Checkpoint`] borrowed from a running simulation: what [`write_atomic_ref`] writes, with
/// the particle store read in place (no copy of the state, no encoded body in memory).
#[derive(Debug, Clone, Copy)]
pub struct CheckpointRef<'a> {
    /// `mesomix` version that writes it.
    pub program_version: &'a str,
    /// The resolved configuration of the run.
    pub resolved_config: &'a str,
    /// Steps done (equilibration included).
    pub step: u64,
    /// The engine's state.
    pub sim: SimStateRef<'a>,
    /// The runner's accumulators.
    pub run: &'a RunState,
}

impl Checkpoint {
    /// The same checkpoint, borrowed.
    pub fn as_ref(&self) -> CheckpointRef<'_> {
        CheckpointRef {
            program_version: &self.program_version,
            resolved_config: &self.resolved_config,
            step: self.step,
            sim: self.sim.as_ref(),
            run: &self.run,
        }
    }
}

/// `FlowV4` borrowed (serialises to the same bytes: a slice as the `Vec` it was).
#[derive(Serialize)]
struct FlowV4Ref<'a> {
    wall_rate: f64,
    ref_pos: &'a [[f64; 3]],
    ref_h: &'a [f64],
    builds_since_sort: u64,
}

/// Particles packed per write into the body (bounds the writer's buffer: 64 Ki × one field).
const PACK_CHUNK: usize = 1 << 16;

/// A writer that counts and checksums what passes through it (the header's length and FNV-1a).
struct Summing<W> {
    inner: W,
    len: u64,
    hash: fnv::FnvHasher,
}

impl<W: Write> Write for Summing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.len += n as u64;
        self.hash.write(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// One value in postcard's wire format onto `w`.
fn put<T: Serialize + ?Sized>(w: &mut impl Write, value: &T) -> std::io::Result<()> {
    postcard::to_io(value, w)
        .map(|_| ())
        .map_err(std::io::Error::other)
}

/// The body of `c` (postcard's wire format of `Body`: its fields one after the other, a `Vec` as
/// its varint length and its elements) written field by field onto `w`, the particles' packed
/// record one field and [`PACK_CHUNK`] particles at a time; returns the body's length and FNV-1a
/// checksum. The bytes are those of `postcard::to_stdvec(&Body::from_checkpoint(..))` (tested),
/// without either buffer.
fn write_body(c: &CheckpointRef<'_>, w: impl Write) -> std::io::Result<(u64, u64)> {
    write_body_in_chunks(c, w, PACK_CHUNK)
}

/// [`write_body`] packing `chunk` particles at a time.
fn write_body_in_chunks(
    c: &CheckpointRef<'_>,
    w: impl Write,
    chunk: usize,
) -> std::io::Result<(u64, u64)> {
    let mut w = Summing {
        inner: w,
        len: 0,
        hash: fnv::FnvHasher::default(),
    };
    put(&mut w, c.program_version)?;
    put(&mut w, c.resolved_config)?;
    put(&mut w, &c.step)?;
    let ps = c.sim.particles;
    let fields = Particles::persistent_fields();
    put(&mut w, &fields)?;
    put(&mut w, &(ps.len() as u64))?;
    put(&mut w, &ps.next_tag())?;
    // `PackedParticles::bytes`: its length, then `Particles::pack_fields` of every particle, which
    // lays the fields out one after the other (a field of every particle, then the next).
    put(
        &mut w,
        &((ps.len() * Particles::packed_size_of(&fields)) as u64),
    )?;
    let mut buf = Vec::new();
    let mut idx = Vec::with_capacity(chunk.min(ps.len()));
    for field in &fields {
        for start in (0..ps.len()).step_by(chunk) {
            idx.clear();
            idx.extend(start..(start + chunk).min(ps.len()));
            buf.clear();
            ps.pack_fields(std::slice::from_ref(field), &idx, &mut buf);
            w.write_all(&buf)?;
        }
    }
    put(&mut w, &CountersV4::from(&c.sim.counters))?;
    put(&mut w, &c.sim.solute_through_walls)?;
    put(
        &mut w,
        &c.sim.flow.map(|f| FlowV4Ref {
            wall_rate: f.wall_rate,
            ref_pos: f.ref_pos,
            ref_h: f.ref_h,
            builds_since_sort: f.builds_since_sort,
        }),
    )?;
    put(&mut w, c.run)?;
    w.flush()?;
    Ok((w.len, w.hash.finish()))
}

/// The file's bytes: header + body.
pub fn encode(c: &Checkpoint) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&[0; 16]);
    let (len, sum) = write_body(&c.as_ref(), &mut out).expect("a Vec takes every byte");
    out[12..20].copy_from_slice(&len.to_le_bytes());
    out[20..28].copy_from_slice(&sum.to_le_bytes());
    out
}

/// Parse a file's bytes (`path` names it in errors).
pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
    let invalid = |why: String| CheckpointError::Invalid {
        path: path.to_owned(),
        why,
    };
    if bytes.len() < HEADER || bytes[..8] != MAGIC {
        return Err(invalid(
            "it does not start with the checkpoint header (give the checkpoint.mmx a run wrote)"
                .into(),
        ));
    }
    let word = |a: usize, b: usize| -> [u8; 8] {
        let mut w = [0u8; 8];
        w[..b - a].copy_from_slice(&bytes[a..b]);
        w
    };
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if !(3..=FORMAT_VERSION).contains(&version) {
        return Err(invalid(format!(
            "format version {version}; this mesomix ({}) reads versions 3 to {FORMAT_VERSION} — \
             continue the run with the mesomix version that wrote it",
            env!("CARGO_PKG_VERSION")
        )));
    }
    let len = u64::from_le_bytes(word(12, 20));
    let sum = u64::from_le_bytes(word(20, 28));
    let body = &bytes[HEADER..];
    if body.len() as u64 != len {
        return Err(invalid(format!(
            "the body is {} bytes, the header says {len} (truncated file)",
            body.len()
        )));
    }
    if checksum(body) != sum {
        return Err(invalid("checksum mismatch (corrupted file)".into()));
    }
    let undecodable = |e: postcard::Error| invalid(format!("cannot decode the body: {e}"));
    // Versions 3 and 4 end with the runner's state without its last field, `series` (added in
    // 5). postcard writes a struct as its fields one after the other, with no length or
    // framing, and `run` is the last field of both old bodies; so an old body followed by the
    // bytes of an empty `ThermoSeries` is the body of the same state with no series sampled.
    let padded;
    let body = if version < 5 {
        let empty = postcard::to_stdvec(&ThermoSeries::default()).expect("series serialise");
        padded = [body, &empty].concat();
        &padded[..]
    } else {
        body
    };
    // The whole body must be one value: bytes left over mean another layout (a file whose
    // version field was changed, say).
    let whole = |left: &[u8]| {
        if left.is_empty() {
            Ok(())
        } else {
            Err(invalid(format!(
                "the body does not have the layout of format version {version} ({} bytes left \
                 over)",
                left.len()
            )))
        }
    };
    if version == 3 {
        let (old, left): (v3::BodyV3, _) = postcard::take_from_bytes(body).map_err(undecodable)?;
        whole(left)?;
        return old.upgrade().map_err(invalid);
    }
    let (body, left): (Body, _) = postcard::take_from_bytes(body).map_err(undecodable)?;
    whole(left)?;
    body.into_checkpoint().map_err(invalid)
}

/// Write `c` to `path` atomically (temporary file in the same directory, fsync, rename, fsync of
/// the directory). On failure the previous file at `path` is left as it was and the temporary file
/// removed.
pub fn write_atomic(path: &Path, c: &Checkpoint) -> Result<(), CheckpointError> {
    write_atomic_ref(path, &c.as_ref())
}

/// [`write_atomic`] of a borrowed checkpoint: the body streamed to the file through a buffer
/// (the header's length and checksum written last), so that writing needs no memory that grows
/// with the particle count.
pub fn write_atomic_ref(path: &Path, c: &CheckpointRef<'_>) -> Result<(), CheckpointError> {
    use std::io::{Seek, SeekFrom};
    let io = |source| CheckpointError::Io {
        action: "write",
        path: path.to_owned(),
        source,
    };
    let mut tmp_name = path.file_name().unwrap_or_default().to_owned();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let written = std::fs::File::create(&tmp)
        .and_then(|mut f| {
            f.write_all(&MAGIC)?;
            f.write_all(&FORMAT_VERSION.to_le_bytes())?;
            f.write_all(&[0; 16])?;
            let mut buffered = std::io::BufWriter::with_capacity(1 << 20, f);
            let (len, sum) = write_body(c, &mut buffered)?;
            let mut f = buffered.into_inner().map_err(|e| e.into_error())?;
            f.seek(SeekFrom::Start(12))?;
            f.write_all(&len.to_le_bytes())?;
            f.write_all(&sum.to_le_bytes())?;
            f.sync_all()
        })
        .and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = written {
        // The previous checkpoint at `path` is untouched; leave no partial file behind (on a full
        // disk it would hold the space the next try needs).
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        // Make the rename itself durable; not every platform can open a directory, so best effort.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Read and check the checkpoint at `path`.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        action: "read",
        path: path.to_owned(),
        source,
    })?;
    decode(&bytes, path)
}

/// A key of the resolved configuration that older checkpoints' configurations lack, with the
/// value their runs had (the default, as `flatten` writes it): `lattice.N.arrangement` (added
/// with format 5).
fn added_later(key: &str) -> Option<(String, &'static str)> {
    let mut parts = key.split('.');
    let (Some("lattice"), Some(n), Some(_)) = (parts.next(), parts.next(), parts.next()) else {
        return None;
    };
    n.parse::<usize>().ok()?;
    Some((format!("lattice.{n}.arrangement"), "\"simple_cubic\""))
}

/// Keys added to the configuration since checkpoints were first written, outside any
/// `[[lattice]]`, with the value the runs before them had (their default, as `flatten` writes
/// it).
const ADDED_LATER: [(&str, &str); 2] = [
    ("smoothing.fixed_point_iterations", "0"),
    ("concentration.antithetic", "false"),
];

/// Keys a restart may change: the run length and everything about output.
fn may_differ(key: &str) -> bool {
    key == "run.steps" || key == "output" || key.starts_with("output.") || key == "profile"
}

/// Flatten a TOML value into `prefix.key = value` lines (arrays of tables indexed `name.0.key`).
fn flatten(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}.{i}"), x, out);
            }
        }
        other => out.push((prefix.to_owned(), other.to_string())),
    }
}

/// The keys whose values differ between the checkpoint's resolved configuration and `resolved`
/// (the restarted run's), leaving out those a restart may change (`run.steps`, `[output]`,
/// `[[profile]]`): `(key, checkpoint value, new value)`, with `"(absent)"` for a missing key.
pub fn physics_differences(saved: &str, resolved: &str) -> Vec<(String, String, String)> {
    let parse = |text: &str| {
        let mut out = Vec::new();
        if let Ok(t) = text.parse::<toml::Table>() {
            flatten("", &toml::Value::Table(t), &mut out);
        }
        out.retain(|(k, _)| {
            let top = k.split('.').next().unwrap_or("");
            !(may_differ(k) || may_differ(top))
        });
        out.into_iter()
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (mut a, mut b) = (parse(saved), parse(resolved));
    // Keys added since a checkpoint was written are absent from its configuration: its run had
    // their default.
    for (key, default) in a
        .iter()
        .chain(b.iter())
        .filter_map(|(k, _)| added_later(k))
        .collect::<Vec<_>>()
    {
        for side in [&mut a, &mut b] {
            side.entry(key.clone())
                .or_insert_with(|| default.to_owned());
        }
    }
    for (key, default) in ADDED_LATER {
        for side in [&mut a, &mut b] {
            side.entry(key.to_owned())
                .or_insert_with(|| default.to_owned());
        }
    }
    let absent = || "(absent)".to_owned();
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| {
            (
                k.clone(),
                a.get(k).cloned().unwrap_or_else(absent),
                b.get(k).cloned().unwrap_or_else(absent),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The streamed body is byte for byte the one-value encoding it replaced (header, length and
    /// checksum included), for any packing chunk, in memory and through the file.
    #[test]
    fn the_streamed_checkpoint_is_the_one_value_encoding() {
        let path =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/couette_v4.mmx");
        let c = read(&path).unwrap();
        assert!(c.sim.particles.len() > 100);
        let body = postcard::to_stdvec(&Body::from_checkpoint(&c)).unwrap();
        let mut reference = Vec::new();
        reference.extend_from_slice(&MAGIC);
        reference.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        reference.extend_from_slice(&(body.len() as u64).to_le_bytes());
        reference.extend_from_slice(&checksum(&body).to_le_bytes());
        reference.extend_from_slice(&body);
        assert_eq!(encode(&c), reference);
        for chunk in [1, 7, 64, 1 << 20] {
            let mut streamed = Vec::new();
            let (len, sum) = write_body_in_chunks(&c.as_ref(), &mut streamed, chunk).unwrap();
            assert_eq!(streamed, body, "chunk {chunk}");
            assert_eq!((len, sum), (body.len() as u64, checksum(&body)));
        }
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join(FILE_NAME);
        write_atomic(&out, &c).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), reference);
        assert!(!dir.path().join("checkpoint.mmx.tmp").exists());
        assert_eq!(read(&out).unwrap().sim, c.sim);
    }

    #[test]
    fn physics_differences_ignore_run_length_and_output() {
        let a = "[run]\nsteps = 10\ndt = 0.1\n[output]\nxyz_every = 5\n[[lattice]]\nphi = 0.4\n";
        let b = "[run]\nsteps = 20\ndt = 0.2\n[output]\nxyz_every = 0\n[[lattice]]\nphi = 0.5\n";
        let d = physics_differences(a, b);
        let keys: Vec<&str> = d.iter().map(|(k, _, _)| k.as_str()).collect();
        assert_eq!(keys, ["lattice.0.phi", "run.dt"]);
        assert_eq!(d[1].1, "0.1");
        assert_eq!(d[1].2, "0.2");
        assert!(physics_differences(a, a).is_empty());
    }
}
