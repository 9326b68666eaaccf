//! The trajectory files read back with the reference readers: ASE (`ase.io.read`, extended XYZ)
//! and VTK (`vtkXMLPolyDataReader`, with the `.pvd` collection parsed by `xml.etree`), both from
//! PyPI. `.ci/run` installs them before `cargo test`; here a missing Python or module is a
//! failure that says how to install it, never a silent pass.
//!
//! A short Couette run with walls and a solute (moving fluid particles between two wall
//! lattices, `pbc = T T F`) writes both formats (and H5MD, read with h5py, with the `h5md`
//! feature); every frame's positions, velocities, φ, tags,
//! masses, h, ρ, species, cell, pbc and time must come back bit for bit.

use mesomix_config::{RunConfig, load_file, parse_overrides};
use mesomix_engine::particles::{Kind, NewParticle, Particles};
use mesomix_engine::sim::Simulation;
use mesomix_run::runner::run_with_observer;
use mesomix_run::trajectory::{TrajectoryWriter, xyz_frame};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// How the readers are installed (the step in `.ci/run`).
const INSTALL: &str = "python3 -m pip install --user 'ase>=3.22' 'vtk>=9.2' 'h5py>=3.8'";

const ASE_READER: &str = r#"
import json, sys
try:
    import numpy as np
    import ase.io
except ImportError as e:
    print(f"MISSING {e}")
    sys.exit(3)

def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1).view(np.uint64).tolist()

out = []
for a in ase.io.read(sys.argv[1], index=":", format="extxyz"):
    cell = a.cell.array
    out.append({
        "n": len(a),
        "step": int(a.info.get("Step", -1)),
        "time": bits([a.info.get("Time", float("nan"))])[0],
        "cell": bits(np.diag(cell)),
        "cell_offdiag": float(np.abs(cell - np.diag(np.diag(cell))).max()),
        "pbc": [bool(p) for p in a.pbc],
        "species": a.get_chemical_symbols(),
        "tag": [int(t) for t in a.arrays["tag"]],
        "pos": bits(a.positions),
        "vel": bits(a.arrays["vel"]),
        "phi": bits(a.arrays["phi"]),
        "mass": bits(a.arrays["mass"]),
        "h": bits(a.arrays["h"]),
        "rho": bits(a.arrays["rho"]),
    })
json.dump(out, sys.stdout)
"#;

const VTK_READER: &str = r#"
import json, os, sys
import xml.etree.ElementTree as ET
try:
    import numpy as np
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
    from vtkmodules.util.numpy_support import vtk_to_numpy
except ImportError as e:
    print(f"MISSING {e}")
    sys.exit(3)

def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1).view(np.uint64).tolist()

pvd = sys.argv[1]
root = ET.parse(pvd).getroot()
assert root.tag == "VTKFile" and root.get("type") == "Collection", root.attrib
out = []
for ds in root.find("Collection").findall("DataSet"):
    path = os.path.join(os.path.dirname(pvd), ds.get("file"))
    r = vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    assert r.GetErrorCode() == 0, (path, r.GetErrorCode())
    o = r.GetOutput()
    pd = o.GetPointData()
    arr = lambda name: vtk_to_numpy(pd.GetArray(name))
    types = {}
    for k in range(pd.GetNumberOfArrays()):
        a = pd.GetArray(k)
        types[pd.GetArrayName(k)] = [a.GetDataTypeAsString(), a.GetNumberOfComponents()]
    verts = o.GetVerts()
    fd = o.GetFieldData()
    out.append({
        "file": ds.get("file"),
        "timestep": bits([float(ds.get("timestep"))])[0],
        "time_field": bits([fd.GetArray("TimeValue").GetValue(0)])[0],
        "step_field": int(fd.GetArray("Step").GetValue(0)),
        "n": o.GetNumberOfPoints(),
        "verts": o.GetNumberOfVerts(),
        "connectivity": vtk_to_numpy(verts.GetConnectivityArray()).tolist(),
        "types": types,
        "points_type": o.GetPoints().GetData().GetDataTypeAsString(),
        "pos": bits(vtk_to_numpy(o.GetPoints().GetData())),
        "tag": arr("tag").tolist(),
        "kind": arr("kind").tolist(),
        "vel": bits(arr("velocity")),
        "phi": bits(arr("phi")),
        "mass": bits(arr("mass")),
        "h": bits(arr("h")),
        "rho": bits(arr("rho")),
    })
json.dump(out, sys.stdout)
"#;

/// The Python interpreter: `$MESOMIX_PYTHON` (e.g. a virtual environment's) or `python3`.
fn python() -> String {
    std::env::var("MESOMIX_PYTHON").unwrap_or_else(|_| "python3".to_owned())
}

/// Run `script` with `arg`; the JSON it prints. A missing interpreter or module fails the test
/// with the install command.
fn read_back(script: &str, arg: &Path, what: &str) -> Vec<Value> {
    let py = python();
    // Tests run in parallel threads of one process, and HDF5 opens its files without
    // close-on-exec: a reader spawned by one test inherits the descriptor (and the flock) of an
    // HDF5 file another test is still writing, so h5py's lock check in a third reader can fail
    // with EAGAIN although every file it reads is closed. The readers only read finished files, so
    // they skip HDF5's file locking.
    let out = Command::new(&py)
        .env("HDF5_USE_FILE_LOCKING", "FALSE")
        .arg("-c")
        .arg(script)
        .arg(arg)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot start `{py}` ({e}) to read back {what}: install Python 3 and the readers \
                 as .ci/run does: {INSTALL}"
            )
        });
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(3) && stdout.starts_with("MISSING") {
        panic!(
            "the reader for {what} is not installed ({}): run .ci/run's install step: {INSTALL}",
            stdout.trim()
        );
    }
    assert!(
        out.status.success(),
        "reading back {what} failed ({}):\n{stderr}",
        out.status
    );
    serde_json::from_str::<Vec<Value>>(&stdout)
        .unwrap_or_else(|e| panic!("reader output for {what} is not JSON ({e}):\n{stdout}"))
}

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_u64().unwrap_or_else(|| panic!("not a u64: {x}")))
        .collect()
}

fn i64s(v: &Value) -> Vec<i64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_i64().unwrap_or_else(|| panic!("not an i64: {x}")))
        .collect()
}

/// The bit patterns of `f` over the particles in tag order.
fn bits(ps: &Particles, f: impl Fn(usize) -> Vec<f64>) -> Vec<u64> {
    ps.indices_by_tag()
        .into_iter()
        .flat_map(&f)
        .map(f64::to_bits)
        .collect()
}

/// Compare the per-particle fields both readers return with the state `ps`.
fn check_particles(frame: &Value, ps: &Particles, label: &str) {
    let idx = ps.indices_by_tag();
    assert_eq!(frame["n"].as_u64(), Some(ps.len() as u64), "{label}: count");
    let tags: Vec<i64> = idx.iter().map(|&i| ps.tag[i] as i64).collect();
    assert_eq!(i64s(&frame["tag"]), tags, "{label}: tags");
    let fields: [(&str, Vec<u64>); 6] = [
        ("pos", bits(ps, |i| ps.pos[i].to_vec())),
        ("vel", bits(ps, |i| ps.vel[i].to_vec())),
        ("phi", bits(ps, |i| vec![ps.phi[i]])),
        ("mass", bits(ps, |i| vec![ps.mass[i]])),
        ("h", bits(ps, |i| vec![ps.h[i]])),
        ("rho", bits(ps, |i| vec![ps.rho[i]])),
    ];
    for (name, want) in fields {
        let got = u64s(&frame[name]);
        assert_eq!(got.len(), want.len(), "{label}: {name} length");
        if let Some(k) = (0..got.len()).find(|&k| got[k] != want[k]) {
            panic!(
                "{label}: {name}[{k}] read back as {} but the simulation had {}",
                f64::from_bits(got[k]),
                f64::from_bits(want[k])
            );
        }
    }
}

/// The Couette example, shortened, with a solute that differs between the lattices.
fn config(extra: &[&str]) -> RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/couette.toml");
    let mut sets: Vec<String> = [
        "run.steps=20",
        "run.equilibration_steps=10",
        "concentration.scheme=paper",
        "lattice.0.phi=0.4",
        "lattice.1.phi=0.25",
        "lattice.2.phi=0.1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    load_file(&path, &parse_overrides(&sets).unwrap()).unwrap()
}

/// A frame the writer wrote: (step, time, state).
type Written = (u64, f64, Particles);

/// Run `cfg` with a trajectory writer into `dir`; the states of the frames written.
fn run_writing(cfg: &RunConfig, dir: &Path) -> Vec<Written> {
    let mut w = TrajectoryWriter::new(dir, &cfg.output, &cfg.sim.sim_box).unwrap();
    let mut written = Vec::new();
    let mut observe = |sim: &Simulation, step, phase| {
        if w.maybe_write(sim, step, phase)? {
            written.push((step, sim.time(), sim.particles().clone()));
        }
        Ok(())
    };
    run_with_observer(cfg, |_| {}, 1, &mut |_| {}, &mut observe).unwrap();
    w.finish().unwrap();
    written
}

#[test]
fn xyz_and_vtk_frames_read_back_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(&[
        "output.xyz_every=5",
        "output.vtk_every=10",
        "output.trajectory_phase=all",
    ]);
    let written = run_writing(&cfg, dir.path());
    let sim_box = cfg.sim.sim_box;

    // Extended XYZ through ASE: every 5 steps from 0 to 30.
    let xyz = read_back(
        ASE_READER,
        &dir.path().join("trajectory.xyz"),
        "trajectory.xyz with ASE",
    );
    assert_eq!(xyz.len(), 7, "XYZ frames");
    let mut xyz_states = written.iter().filter(|(s, _, _)| s % 5 == 0);
    for (k, frame) in xyz.iter().enumerate() {
        let (step, time, ps) = xyz_states.next().unwrap();
        let label = format!("XYZ frame {k} (step {step})");
        assert_eq!(frame["step"].as_u64(), Some(*step), "{label}");
        assert_eq!(
            frame["time"].as_u64(),
            Some(time.to_bits()),
            "{label}: Time"
        );
        let cell: Vec<u64> = sim_box.lengths.iter().map(|l| l.to_bits()).collect();
        assert_eq!(u64s(&frame["cell"]), cell, "{label}: Lattice");
        assert_eq!(
            frame["cell_offdiag"].as_f64(),
            Some(0.0),
            "{label}: Lattice"
        );
        let pbc: Vec<bool> = frame["pbc"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_bool().unwrap())
            .collect();
        assert_eq!(pbc, [true, true, false], "{label}: pbc");
        let species: Vec<&str> = ps
            .indices_by_tag()
            .into_iter()
            .map(|i| if ps.kind[i] == Kind::Wall { "W" } else { "F" })
            .collect();
        let got: Vec<&str> = frame["species"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        assert_eq!(got, species, "{label}: species");
        check_particles(frame, ps, &label);
    }
    // The run moved the fluid and has three different φ: the comparison is not trivial.
    let (first, last) = (&written[0].2, &written.last().unwrap().2);
    assert_ne!(first.pos, last.pos);
    let mut phis = first.phi.clone();
    phis.sort_by(f64::total_cmp);
    phis.dedup();
    assert!(phis.len() >= 3, "{phis:?}");

    // VTK through vtkXMLPolyDataReader, frames listed by the .pvd: every 10 steps.
    let vtk = read_back(
        VTK_READER,
        &dir.path().join("trajectory.pvd"),
        "trajectory.pvd with VTK",
    );
    assert_eq!(vtk.len(), 4, "VTK frames");
    let mut vtk_states = written.iter().filter(|(s, _, _)| s % 10 == 0);
    for frame in &vtk {
        let (step, time, ps) = vtk_states.next().unwrap();
        let label = format!("VTK frame {}", frame["file"]);
        assert_eq!(
            frame["file"].as_str(),
            Some(&*format!("vtk/frame_{step}.vtp"))
        );
        assert_eq!(frame["timestep"].as_u64(), Some(time.to_bits()), "{label}");
        assert_eq!(
            frame["time_field"].as_u64(),
            Some(time.to_bits()),
            "{label}"
        );
        assert_eq!(frame["step_field"].as_u64(), Some(*step), "{label}");
        assert_eq!(frame["verts"].as_u64(), Some(ps.len() as u64), "{label}");
        let conn: Vec<i64> = (0..ps.len() as i64).collect();
        assert_eq!(i64s(&frame["connectivity"]), conn, "{label}");
        assert_eq!(frame["points_type"].as_str(), Some("double"), "{label}");
        for (name, ty, comps) in [
            ("tag", "long long", 1),
            ("kind", "int", 1),
            ("mass", "double", 1),
            ("h", "double", 1),
            ("phi", "double", 1),
            ("rho", "double", 1),
            ("velocity", "double", 3),
        ] {
            assert_eq!(
                frame["types"][name],
                serde_json::json!([ty, comps]),
                "{label}: array {name}"
            );
        }
        let kinds: Vec<i64> = ps
            .indices_by_tag()
            .into_iter()
            .map(|i| i64::from(ps.kind[i] == Kind::Wall))
            .collect();
        assert_eq!(i64s(&frame["kind"]), kinds, "{label}: kind");
        check_particles(frame, ps, &label);
    }
}

/// Three frames of `cfg`'s initial particles: all of them, every third one removed, then `extra`
/// new particles added (fresh tags).
fn changing_frames(cfg: &RunConfig, extra: usize) -> Vec<Particles> {
    let sim = Simulation::new(cfg.sim.clone()).unwrap();
    let mut ps = sim.particles().clone();
    let mut frames: Vec<Particles> = vec![ps.clone()];
    for i in (0..ps.len()).rev().step_by(3) {
        ps.swap_remove(i);
    }
    frames.push(ps.clone());
    for k in 0..extra {
        ps.push(NewParticle {
            kind: Kind::Fluid,
            pos: [1.0 + k as f64 / 7.0, 2.0, 30.0],
            vel: [0.1, -0.2, 1e-9],
            mass: 12.5,
            phi: 1.0 / 3.0,
            h: 4.25,
            group: 1,
        });
    }
    frames.push(ps);
    frames
}

#[test]
fn xyz_frames_with_a_changing_particle_count_read_back() {
    // Particles vanish and appear between frames (as split/merge will do); tags are kept.
    let cfg = config(&[]);
    let frames = changing_frames(&cfg, 5);
    let dir = tempfile::tempdir().unwrap();
    let path: PathBuf = dir.path().join("variable.xyz");
    let text: String = frames
        .iter()
        .enumerate()
        .map(|(k, f)| xyz_frame(f, &cfg.sim.sim_box, &format!("Time={k} Step={k}")))
        .collect();
    std::fs::write(&path, text).unwrap();
    let back = read_back(ASE_READER, &path, "variable.xyz with ASE");
    assert_eq!(back.len(), 3);
    for (k, (frame, ps)) in back.iter().zip(&frames).enumerate() {
        check_particles(frame, ps, &format!("frame {k}"));
    }
    assert_ne!(back[0]["n"], back[1]["n"]);
    assert_ne!(back[1]["n"], back[2]["n"]);
}

/// H5MD through h5py: per frame, the rows with id ≥ 0 (the rest must be fill values), the step
/// and time of every element, and the header and box.
#[cfg(feature = "h5md")]
const H5PY_READER: &str = r#"
import json, sys
try:
    import numpy as np
    import h5py
except ImportError as e:
    print(f"MISSING {e}")
    sys.exit(3)

def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1).view(np.uint64).tolist()

def text(v):
    return v.decode() if isinstance(v, bytes) else str(v)

f = h5py.File(sys.argv[1], "r")
all_ = f["particles/all"]
elements = ["position", "velocity", "id", "species", "mass", "phi", "h", "density"]
steps = {e: all_[e]["step"][:].tolist() for e in elements}
times = {e: bits(all_[e]["time"][:]) for e in elements}
frames = []
for k in range(all_["id/value"].shape[0]):
    ids = all_["id/value"][k]
    n = int((ids >= 0).sum())
    assert (ids[:n] >= 0).all() and (ids[n:] == -1).all(), ids
    pad = all_["position/value"][k][n:]
    assert np.isnan(pad).all(), pad
    assert (all_["species/value"][k][n:] == -1).all()
    frames.append({
        "n": n,
        "tag": ids[:n].tolist(),
        "species": all_["species/value"][k][:n].tolist(),
        "pos": bits(all_["position/value"][k][:n]),
        "vel": bits(all_["velocity/value"][k][:n]),
        "phi": bits(all_["phi/value"][k][:n]),
        "mass": bits(all_["mass/value"][k][:n]),
        "h": bits(all_["h/value"][k][:n]),
        "rho": bits(all_["density/value"][k][:n]),
    })
out = {
    "version": f["h5md"].attrs["version"].tolist(),
    "creator": text(f["h5md/creator"].attrs["name"]),
    "dimension": int(all_["box"].attrs["dimension"]),
    "boundary": [text(b) for b in all_["box"].attrs["boundary"]],
    "edges": bits(all_["box/edges"][:]),
    "steps": steps,
    "times": times,
    "frames": frames,
}
json.dump([out], sys.stdout)
"#;

#[cfg(feature = "h5md")]
#[test]
fn h5md_frames_read_back_bit_for_bit_with_h5py() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(&["output.h5md_every=10", "output.trajectory_phase=all"]);
    let written = run_writing(&cfg, dir.path());
    let back = read_back(
        H5PY_READER,
        &dir.path().join("trajectory.h5md"),
        "trajectory.h5md with h5py (pip install h5py)",
    );
    let h = &back[0];
    assert_eq!(h["version"], serde_json::json!([1, 1]));
    assert_eq!(h["creator"], "mesomix");
    assert_eq!(h["dimension"], 3);
    assert_eq!(
        h["boundary"],
        serde_json::json!(["periodic", "periodic", "none"])
    );
    let edges: Vec<u64> = cfg
        .sim
        .sim_box
        .lengths
        .iter()
        .map(|l| l.to_bits())
        .collect();
    assert_eq!(u64s(&h["edges"]), edges);
    let frames = h["frames"].as_array().unwrap();
    assert_eq!(frames.len(), written.len());
    assert_eq!(frames.len(), 4, "steps 0, 10, 20, 30");
    for el in [
        "position", "velocity", "id", "species", "mass", "phi", "h", "density",
    ] {
        let steps: Vec<u64> = written.iter().map(|w| w.0).collect();
        let times: Vec<u64> = written.iter().map(|w| w.1.to_bits()).collect();
        assert_eq!(u64s(&h["steps"][el]), steps, "{el}/step");
        assert_eq!(u64s(&h["times"][el]), times, "{el}/time");
    }
    for (k, (frame, (_, _, ps))) in frames.iter().zip(&written).enumerate() {
        let label = format!("H5MD frame {k}");
        let kinds: Vec<i64> = ps
            .indices_by_tag()
            .into_iter()
            .map(|i| i64::from(ps.kind[i] == Kind::Wall))
            .collect();
        assert_eq!(i64s(&frame["species"]), kinds, "{label}: species");
        check_particles(frame, ps, &label);
    }
}

#[cfg(feature = "h5md")]
#[test]
fn h5md_with_a_changing_particle_count_reads_back() {
    use mesomix_run::h5md::H5mdWriter;
    // Particles vanish, then more appear than there were at first (the particle dimension
    // grows); rows past each frame's count must hold the fill values.
    let cfg = config(&[]);
    // A third of the particles go, then that many + 7 come: the last frame is the largest.
    let n = Simulation::new(cfg.sim.clone()).unwrap().particles().len();
    let frames = changing_frames(&cfg, n.div_ceil(3) + 7);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("variable.h5md");
    let mut w = H5mdWriter::create(&path, &cfg.sim.sim_box).unwrap();
    for (k, f) in frames.iter().enumerate() {
        w.write_frame(f, k as f64 * 0.5, k as u64).unwrap();
    }
    drop(w);
    let back = read_back(H5PY_READER, &path, "variable.h5md with h5py");
    let got = back[0]["frames"].as_array().unwrap();
    assert_eq!(got.len(), 3);
    for (k, (frame, ps)) in got.iter().zip(&frames).enumerate() {
        check_particles(frame, ps, &format!("frame {k}"));
    }
    assert!(frames[2].len() > frames[0].len());
}
