//! The fuzz targets' property on stable Rust, in CI: every reader of `rea_core::io`, fed a few
//! thousand deterministic mutations of valid files, returns `Ok` or `Err` — never a panic —
//! in bounded time and without allocating beyond a multiple of its input.
//!
//! Readers: TRC, storage (.mot/.sto), ExternalLoads, MarkerSet, IK task set and IK set-up,
//! C3D (data and parameters), `.osim`, URDF. What a reader accepts also goes through the
//! matching writer (and, for C3D, the force-plate computation), which must not panic either.
//!
//! Seeds: files written by rea's own writers from the built-in model and a synthetic C3D
//! trial (always available), plus the OpenSim subject01 files of `../shared/data` when
//! present (skipped with a message otherwise). Mutations (xorshift64*, fixed seeds): bit
//! flips, random bytes, truncations, inserted bytes (XML and number punctuation), deleted
//! and duplicated ranges, numbers replaced by huge, negative, NaN or overflowing values; for
//! C3D also the header words (counts, first/last frame, data block, samples per frame) and
//! the count parameters (`POINT:USED`, `POINT:FRAMES`, `ANALOG:USED`, `TRIAL:ACTUAL_*`, ...)
//! set to 0, -1, 32767 or 65535, and one targeted case: a file claiming 2^31 frames.
//!
//! `REA_FUZZ_SCALE=50 cargo test --release -p rea-core --test parsers_never_panic` runs 50
//! times as many rounds (and `REA_FUZZ_SEED=n` other streams) for a longer hunt by hand.
//!
//! Bounds: each parse must finish within 2 s (a hang guard, far above the ~1-10 ms a parse
//! takes here in release) and no single allocation may exceed 64 x the input + 4 MiB (a
//! counting global allocator of this test binary measures it per thread). The cargo-fuzz
//! targets in `fuzz/` explore further with coverage guidance on nightly (fuzz/README.md).
//!
//! The older, narrower checks stay where they are: tests/rust/io_formats.rs (prefixes and
//! line deletions of the real text files) and tests/rust/c3d.rs (4000 random byte changes of
//! a C3D, with which truncations are accepted).

#![allow(clippy::unwrap_used)]
// The counting allocator below is the only unsafe code: a `GlobalAlloc` must be an
// `unsafe impl`; it forwards every call unchanged to `System` (test binary only).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rea_core::builtin::full_body;
use rea_core::io::c3d::{
    Analogs, C3dData, Event, ForcePlate, WriteOptions, c3d_bytes, force_plate_outputs, parse_c3d,
    parse_c3d_parameters,
};
use rea_core::io::external_loads::{ExternalForce, ExternalLoads};
use rea_core::io::ik_tasks::{IkSetup, IkTaskSet};
use rea_core::io::marker_set::{self, MarkerSpec};
use rea_core::io::osim::{model_to_osim_string, osim_from_str};
use rea_core::io::storage::Table;
use rea_core::io::trc::Markers;
use rea_core::io::urdf::{MarkerDef, model_from_urdf_str, model_to_urdf_string};
use rea_core::spatial::Vec3;

// ------------------------------------------------------------------ allocation accounting

/// `System`, recording the largest single allocation of the current thread while
/// `TRACKING` is set (thread-local: the test harness runs tests on several threads).
struct Counting;

thread_local! {
    static TRACKING: Cell<bool> = const { Cell::new(false) };
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

fn record(size: usize) {
    let _ = TRACKING.try_with(|t| {
        if t.get() {
            let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        record(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        record(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        record(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

// ------------------------------------------------------------------ the harness

/// xorshift64*: a tiny fixed-seed generator.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

/// A reader under test: parses bytes, runs its writer on success, says whether it accepted.
type Parser = fn(&[u8]) -> bool;

/// What one input did: accepted or not, time, largest allocation.
struct Outcome {
    accepted: bool,
    elapsed: Duration,
    largest: usize,
}

/// Runs `parse` on `input` under `catch_unwind`; `Err` carries the panic message.
fn run_one(parse: Parser, input: &[u8]) -> Result<Outcome, String> {
    LARGEST.with(|l| l.set(0));
    TRACKING.with(|t| t.set(true));
    let t0 = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(|| parse(input)));
    let elapsed = t0.elapsed();
    TRACKING.with(|t| t.set(false));
    let largest = LARGEST.with(|l| l.get());
    match r {
        Ok(accepted) => Ok(Outcome {
            accepted,
            elapsed,
            largest,
        }),
        Err(p) => Err(p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panic".into())),
    }
}

const NUMBERS: [&str; 14] = [
    "99999999999999999999",
    "18446744073709551616",
    "4294967296",
    "2147483648",
    "65536",
    "-1",
    "-2147483649",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    "inf",
    "1.7976931348623157e309",
];

const PUNCTUATION: &[u8] = b"<>/\"='\t\n\r -.e+0123456789NaAx&;![]?";

/// One random edit of `b`.
fn mutate(b: &mut Vec<u8>, rng: &mut Rng) {
    let len = b.len();
    match rng.below(8) {
        0 if len > 0 => {
            let i = rng.below(len);
            b[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = rng.below(len);
            b[i] = rng.next() as u8;
        }
        2 => b.truncate(rng.below(len + 1)),
        3 => {
            let at = rng.below(len + 1);
            let n = 1 + rng.below(16);
            let ins: Vec<u8> = (0..n)
                .map(|_| PUNCTUATION[rng.below(PUNCTUATION.len())])
                .collect();
            b.splice(at..at, ins);
        }
        4 if len > 0 => {
            let at = rng.below(len);
            let n = 1 + rng.below(64.min(len - at));
            b.drain(at..at + n);
        }
        5 if len > 0 => {
            let at = rng.below(len);
            let n = 1 + rng.below(256.min(len - at));
            let chunk = b[at..at + n].to_vec();
            let to = rng.below(len + 1);
            b.splice(to..to, chunk);
        }
        6 => {
            // A number (digits, sign, dot) replaced by an extreme value.
            let start = rng.below(len + 1);
            if let Some(i) = (start..len).find(|&i| b[i].is_ascii_digit()) {
                let mut j = i;
                while j < len && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'-') {
                    j += 1;
                }
                let v = NUMBERS[rng.below(NUMBERS.len())].as_bytes().to_vec();
                b.splice(i..j, v);
            }
        }
        _ if len > 1 => {
            // Two ranges swapped (reordered elements, lines, fields).
            let (x, y) = (rng.below(len), rng.below(len));
            let (x, y) = (x.min(y), x.max(y));
            let n = (1 + rng.below(32)).min(y - x).min(len - y);
            for k in 0..n {
                b.swap(x + k, y + k);
            }
        }
        _ => b.push(rng.next() as u8),
    }
}

/// The failures of one reader on `n` mutations of each seed (plus the seeds themselves).
#[derive(Default)]
struct Report {
    runs: usize,
    accepted: usize,
    failures: Vec<String>,
}

fn check(report: &mut Report, name: &str, parse: Parser, input: &[u8]) {
    report.runs += 1;
    let limit = 64 * input.len() + (4 << 20);
    match run_one(parse, input) {
        Ok(o) => {
            report.accepted += usize::from(o.accepted);
            if o.elapsed > Duration::from_secs(2) {
                report.failures.push(format!(
                    "{name}: took {:?} on a {}-byte input",
                    o.elapsed,
                    input.len()
                ));
            }
            if o.largest > limit {
                report.failures.push(format!(
                    "{name}: allocated {} bytes at once on a {}-byte input (limit {limit})",
                    o.largest,
                    input.len()
                ));
            }
        }
        Err(msg) => {
            let dir = std::env::temp_dir().join("rea-parsers-never-panic");
            let _ = std::fs::create_dir_all(&dir);
            let file = dir.join(format!("{name}-{}.bin", report.failures.len()));
            let _ = std::fs::write(&file, input);
            report.failures.push(format!(
                "{name}: PANIC '{msg}' (input saved to {})",
                file.display()
            ));
        }
    }
}

/// `REA_FUZZ_SCALE` (default 1) multiplies the rounds, e.g. 50 for a longer hunt by hand;
/// `REA_FUZZ_SEED` changes the mutation streams.
fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn fuzz(name: &str, parse: Parser, seeds: &[Vec<u8>], per_seed: usize, seed: u64) -> Report {
    let mut report = Report::default();
    let scale = env_number("REA_FUZZ_SCALE", 1).max(1) as usize;
    let per_seed = per_seed * scale;
    let mut rng = Rng((seed ^ env_number("REA_FUZZ_SEED", 0).wrapping_mul(0x9E37_79B9)) | 1);
    for s in seeds {
        check(&mut report, name, parse, s);
        // Large seeds get fewer rounds: the number of parsed bytes stays bounded.
        let rounds = per_seed.min(scale * (40 << 20) / s.len().max(1)).max(100);
        for _ in 0..rounds {
            let mut b = s.clone();
            for _ in 0..1 + rng.below(4) {
                mutate(&mut b, &mut rng);
            }
            check(&mut report, name, parse, &b);
        }
    }
    report
}

fn assert_clean(r: &Report, name: &str, must_accept_some: bool) {
    eprintln!(
        "{name}: {} inputs, {} accepted, {} failures",
        r.runs,
        r.accepted,
        r.failures.len()
    );
    assert!(
        r.failures.is_empty(),
        "{name}: {} failures:\n{}",
        r.failures.len(),
        r.failures.join("\n")
    );
    // The seeds are valid, so a reader that accepts nothing is broken (or the seeds are).
    if must_accept_some {
        assert!(
            r.accepted > 0,
            "{name}: accepted no input, not even the seeds"
        );
    }
}

// ------------------------------------------------------------------ seeds

fn shared_dir() -> Option<PathBuf> {
    let p = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/opensim-gait2354-subject01"
    ));
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!(
            "SKIPPED (seeds only): shared data not found at {} (clone ../shared beside the \
             repository); fuzzing the generated seeds alone",
            p.display()
        );
        None
    }
}

fn shared(names: &[&str]) -> Vec<Vec<u8>> {
    let Some(dir) = shared_dir() else {
        return Vec::new();
    };
    names
        .iter()
        .filter_map(|n| std::fs::read(dir.join(n)).ok())
        .collect()
}

fn text(b: &[u8]) -> std::borrow::Cow<'_, str> {
    String::from_utf8_lossy(b)
}

fn builtin_markers() -> Markers {
    let model = full_body(1.7, 70.0).unwrap();
    let nm = model.n_markers();
    let n = 12;
    let mut positions = Vec::new();
    for f in 0..n {
        for m in 0..nm {
            if m == 2 && (3..5).contains(&f) {
                positions.extend([f64::NAN; 3]);
            } else {
                positions.extend([0.01 * f as f64 + 0.1 * m as f64, 1.0 - 0.02 * m as f64, 0.3]);
            }
        }
    }
    Markers {
        names: model.markers().iter().map(|m| m.name.clone()).collect(),
        rate: 100.0,
        camera_rate: 100.0,
        time: (0..n).map(|f| f as f64 / 100.0).collect(),
        frame_numbers: (1..=n as i64).collect(),
        positions,
        original_units: "mm".into(),
        orig_data_rate: 100.0,
        orig_data_start_frame: 1,
        orig_num_frames: n as i64,
        file_name: "seed.trc".into(),
    }
}

/// A small C3D trial: 3 points, 10 frames at 50 Hz, a type-2 and a type-4 plate, events.
fn c3d_seed() -> C3dData {
    let (n, spf) = (10usize, 4usize);
    let mut positions = Vec::new();
    let mut residuals = Vec::new();
    for f in 0..n {
        for m in 0..3 {
            if m == 1 && f == 4 {
                positions.extend([f64::NAN; 3]);
                residuals.push(-1.0);
            } else {
                positions.extend([0.1 * m as f64 + 0.01 * f as f64, 0.2, 0.9 - 0.1 * m as f64]);
                residuals.push(0.5);
            }
        }
    }
    let markers = Markers {
        names: ["A", "B", "C"].map(String::from).to_vec(),
        rate: 50.0,
        camera_rate: 50.0,
        time: (0..n).map(|f| f as f64 / 50.0).collect(),
        frame_numbers: (1..=n as i64).collect(),
        positions,
        original_units: "mm".into(),
        orig_data_rate: 50.0,
        orig_data_start_frame: 1,
        orig_num_frames: n as i64,
        file_name: "seed.c3d".into(),
    };
    let nc = 12;
    let ns = n * spf;
    let data: Vec<f64> = (0..ns * nc)
        .map(|i| {
            let (s, c) = (i / nc, i % nc);
            if c % 6 == 2 {
                -600.0 - s as f64
            } else {
                (c as f64 + 1.0) * (0.1 * s as f64).sin()
            }
        })
        .collect();
    let corners = |x: f64| {
        [
            [x + 0.2, 0.3, 0.0],
            [x - 0.2, 0.3, 0.0],
            [x - 0.2, -0.3, 0.0],
            [x + 0.2, -0.3, 0.0],
        ]
    };
    let mut cal = [[0.0; 6]; 6];
    for (i, row) in cal.iter_mut().enumerate() {
        row[i] = 100.0 + i as f64;
        row[(i + 1) % 6] = 1.5;
    }
    C3dData {
        markers,
        residuals,
        analog: Analogs {
            labels: (0..nc).map(|k| format!("ch{k}")).collect(),
            units: (0..nc)
                .map(|k| if k % 6 < 3 { "N" } else { "Nmm" }.to_string())
                .collect(),
            descriptions: vec![String::new(); nc],
            rate: 50.0 * spf as f64,
            time: (0..ns).map(|i| i as f64 / 200.0).collect(),
            data,
        },
        force_plates: vec![
            ForcePlate {
                plate_type: 2,
                corners: corners(0.3),
                origin: [0.001, -0.002, -0.04],
                channels: (0..6).collect(),
                cal_matrix: None,
                cop_poly: None,
            },
            ForcePlate {
                plate_type: 4,
                corners: corners(0.9),
                origin: [0.0, 0.0, -0.04],
                channels: (6..12).collect(),
                cal_matrix: Some(cal),
                cop_poly: None,
            },
        ],
        events: vec![Event {
            context: "Right".into(),
            label: "Foot Strike".into(),
            time: 0.05,
        }],
    }
}

const IK_TASKS: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <InverseKinematicsTool name="subject01">
    <model_file>subject01.osim</model_file>
    <IKTaskSet name="gait2354_IK">
      <objects>
        <IKMarkerTask name="Sternum"><apply>true</apply><weight>1</weight></IKMarkerTask>
        <IKMarkerTask name="R.ASIS"><apply>false</apply><weight>10.5</weight></IKMarkerTask>
        <IKCoordinateTask name="subtalar_angle_r"><apply>true</apply><weight>1000</weight>
          <value_type>manual_value</value_type><value>0.1</value></IKCoordinateTask>
      </objects>
    </IKTaskSet>
    <marker_file>walk.trc</marker_file>
    <output_motion_file>ik.mot</output_motion_file>
    <time_range> 0.5 2.5</time_range>
  </InverseKinematicsTool>
</OpenSimDocument>
"#;

// ------------------------------------------------------------------ the readers

const P: &str = "fuzz.input";

fn parse_trc(b: &[u8]) -> bool {
    match Markers::from_str(&text(b), Path::new(P)) {
        Ok(m) => {
            let _ = m.to_trc_string();
            true
        }
        Err(_) => false,
    }
}

fn parse_storage(b: &[u8]) -> bool {
    match Table::from_str(&text(b), Path::new(P)) {
        Ok(t) => {
            let _ = t.to_sto_string();
            true
        }
        Err(_) => false,
    }
}

fn parse_external_loads(b: &[u8]) -> bool {
    match ExternalLoads::from_str(&text(b), Path::new(P)) {
        Ok(l) => {
            let _ = l.to_xml_string();
            true
        }
        Err(_) => false,
    }
}

fn parse_marker_set(b: &[u8]) -> bool {
    match marker_set::parse_marker_set_str(&text(b), Path::new(P)) {
        Ok(m) => {
            let _ = marker_set::to_xml_string(&m);
            true
        }
        Err(_) => false,
    }
}

fn parse_ik(b: &[u8]) -> bool {
    let t = text(b);
    let a = IkTaskSet::from_str(&t, Path::new(P)).is_ok();
    let s = IkSetup::from_str(&t, Path::new(P)).is_ok();
    a || s
}

/// Coordinate names (sorted) and marker names (in order) of a model.
///
/// Coordinates are compared as a set: a joint whose axes one `SpatialTransform` cannot hold
/// (e.g. two nearly collinear rotation axes, which this test's number mutations produce) is
/// written as a chain of CustomJoints, and reading the chain back lists the joint's
/// coordinates link by link, so their order in `q` can change (found by this test; the
/// names, and so everything addressed by name, are kept).
fn names(m: &rea_core::model::Model) -> (Vec<String>, Vec<String>) {
    let mut coordinates: Vec<String> = m.coordinates().iter().map(|c| c.name.clone()).collect();
    coordinates.sort();
    (
        coordinates,
        m.markers().iter().map(|c| c.name.clone()).collect(),
    )
}

/// As fuzz/fuzz_targets/osim.rs: what the writer writes reads back with the same names.
fn parse_osim(b: &[u8]) -> bool {
    match osim_from_str(&text(b), Path::new(P)) {
        Ok(o) => {
            if let Ok(written) = model_to_osim_string(&o.model) {
                let back = osim_from_str(&written, Path::new(P))
                    .expect("a model rea wrote must read back");
                assert_eq!(names(&back.model), names(&o.model));
            }
            true
        }
        Err(_) => false,
    }
}

fn parse_urdf(b: &[u8]) -> bool {
    let markers = [MarkerDef {
        name: "m".into(),
        parent: "pelvis".into(),
        location: [0.0, 0.1, 0.0],
        weight: 1.0,
    }];
    let t = text(b);
    let with = model_from_urdf_str(&t, Path::new(P), Vec3::new(0.0, -9.81, 0.0), &markers);
    let without = model_from_urdf_str(&t, Path::new(P), Vec3::new(0.0, -9.81, 0.0), &[]);
    // As fuzz/fuzz_targets/urdf.rs: what the writer writes reads back with the same names.
    if let Ok(m) = &without
        && let Ok(written) = model_to_urdf_string(m)
    {
        let g = Vec3::new(0.0, -9.81, 0.0);
        let back = model_from_urdf_str(&written, Path::new(P), g, &[])
            .expect("a URDF rea wrote must read back");
        assert_eq!(names(&back).0, names(m).0);
    }
    with.is_ok() || without.is_ok()
}

fn parse_c3d_file(b: &[u8]) -> bool {
    let _ = parse_c3d_parameters(b, Path::new(P));
    match parse_c3d(b, Path::new(P)) {
        Ok(d) => {
            let _ = force_plate_outputs(&d);
            let _ = c3d_bytes(&d, &WriteOptions::default());
            true
        }
        Err(_) => false,
    }
}

// ------------------------------------------------------------------ the tests

#[test]
fn trc_never_panics() {
    let mut seeds = vec![builtin_markers().to_trc_string().unwrap().into_bytes()];
    seeds.extend(shared(&["subject01_walk1.trc"]));
    assert_clean(&fuzz("trc", parse_trc, &seeds, 3000, 1), "trc", true);
}

#[test]
fn storage_never_panics() {
    let m = builtin_markers();
    let cols: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
    let data: Vec<f64> = (0..30).map(|i| (i as f64 * 0.37).sin() * 100.0).collect();
    let t = Table::new("seed", cols, m.time[..10].to_vec(), data, true).unwrap();
    let mut seeds = vec![t.to_sto_string().unwrap().into_bytes()];
    seeds.extend(shared(&[
        "subject01_walk1_ik.mot",
        "subject01_walk1_grf.mot",
    ]));
    assert_clean(
        &fuzz("storage", parse_storage, &seeds, 3000, 2),
        "storage",
        true,
    );
}

#[test]
fn external_loads_never_panics() {
    let f = |name: &str, body: &str, p: &str| ExternalForce {
        name: name.into(),
        applies_force: true,
        applied_to_body: body.into(),
        force_expressed_in_body: "ground".into(),
        point_expressed_in_body: "ground".into(),
        force_identifier: Some(format!("{p}force_v")),
        point_identifier: Some(format!("{p}force_p")),
        torque_identifier: Some(format!("{p}torque_")),
        data_source_name: None,
    };
    let loads = ExternalLoads {
        name: "seed".into(),
        forces: vec![f("right", "calcn_r", ""), f("left", "calcn_l", "1_")],
        datafile: Some("grf.mot".into()),
        external_loads_model_kinematics_file: None,
        lowpass_cutoff_frequency_for_load_kinematics: Some(6.0),
    };
    let mut seeds = vec![loads.to_xml_string().unwrap().into_bytes()];
    seeds.extend(shared(&["subject01_walk1_grf.xml"]));
    let r = fuzz("external_loads", parse_external_loads, &seeds, 3000, 3);
    assert_clean(&r, "external_loads", true);
}

#[test]
fn marker_set_never_panics() {
    let model = full_body(1.7, 70.0).unwrap();
    let specs: Vec<MarkerSpec> = model
        .markers()
        .iter()
        .map(|m| MarkerSpec {
            name: m.name.clone(),
            parent: model.segments()[m.segment.0].name.clone(),
            location: [m.location.x, m.location.y, m.location.z],
            fixed: false,
        })
        .collect();
    let mut seeds = vec![marker_set::to_xml_string(&specs).unwrap().into_bytes()];
    seeds.extend(shared(&["gait2354_Scale_MarkerSet.xml"]));
    let r = fuzz("marker_set", parse_marker_set, &seeds, 2000, 4);
    assert_clean(&r, "marker_set", true);
}

#[test]
fn ik_tasks_never_panic() {
    let mut seeds = vec![IK_TASKS.as_bytes().to_vec()];
    seeds.extend(shared(&[
        "subject01_Setup_IK.xml",
        "subject01_Setup_Scale.xml",
    ]));
    assert_clean(
        &fuzz("ik_tasks", parse_ik, &seeds, 3000, 5),
        "ik_tasks",
        true,
    );
}

#[test]
fn osim_never_panics() {
    let model = full_body(1.7, 70.0).unwrap();
    let mut seeds = vec![model_to_osim_string(&model).unwrap().into_bytes()];
    seeds.extend(shared(&["subject01_simbody.osim"]));
    assert_clean(&fuzz("osim", parse_osim, &seeds, 1500, 6), "osim", true);
}

#[test]
fn urdf_never_panics() {
    let model = full_body(1.7, 70.0).unwrap();
    let seeds = vec![model_to_urdf_string(&model).unwrap().into_bytes()];
    assert_clean(&fuzz("urdf", parse_urdf, &seeds, 3000, 7), "urdf", true);
}

#[test]
fn c3d_never_panics() {
    let d = c3d_seed();
    let mut seeds = vec![c3d_bytes(&d, &WriteOptions::default()).unwrap()];
    let integer = WriteOptions {
        storage: rea_core::io::c3d::PointStorage::Integer,
        processor: rea_core::io::c3d::Processor::Dec,
    };
    seeds.push(c3d_bytes(&d, &integer).unwrap());
    assert_clean(&fuzz("c3d", parse_c3d_file, &seeds, 3000, 8), "c3d", true);
}

/// Byte offset of the first value of parameter `group:name` in `bytes` (record layout of the
/// C3D guide: name length, group id, name, next-record offset, type, dimension count,
/// dimensions, data).
fn param_data_offset(bytes: &[u8], group: &str, name: &str) -> Option<(usize, usize)> {
    let p = parse_c3d_parameters(bytes, Path::new(P)).ok()?;
    let rec = p.get(group, name)?;
    let name_len = usize::from((bytes[rec.offset] as i8).unsigned_abs());
    let at = rec.offset + 2 + name_len + 2;
    let ty = bytes[at] as i8;
    let n_dims = usize::from(bytes[at + 1]);
    Some((at + 2 + n_dims, usize::from(ty.unsigned_abs())))
}

fn set_u16(b: &mut [u8], at: usize, v: u16) {
    b[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

/// Appends a group `TRIAL` with `ACTUAL_START_FIELD = (1, 0)` and `ACTUAL_END_FIELD = (lo,
/// hi)` (two 16-bit words each, as long files store frame counts beyond 65535) after the
/// last parameter record of an Intel file, in the padding of the parameter section. rea's
/// writer makes no TRIAL group, so the test builds one by hand (C3D guide record layout).
fn append_trial_group(b: &mut [u8], lo: u16, hi: u16) {
    let start = (usize::from(b[0]) - 1) * 512;
    let end = start + 512 * usize::from(b[start + 2]);
    // Walk the records to the last one (next-record offset 0).
    let mut pos = start + 4;
    let last_off_pos = loop {
        let n = usize::from((b[pos] as i8).unsigned_abs());
        let off_pos = pos + 2 + n;
        let next = i16::from_le_bytes([b[off_pos], b[off_pos + 1]]);
        if next == 0 {
            break off_pos;
        }
        pos = off_pos + next as usize;
    };
    // Its end: group (description) or parameter (type, dims, data, description).
    let body = last_off_pos + 2;
    let record_end = if (b[pos + 1] as i8) < 0 {
        body + 1 + usize::from(b[body])
    } else {
        let ty = (b[body] as i8).unsigned_abs() as usize;
        let n_dims = usize::from(b[body + 1]);
        let count: usize = b[body + 2..body + 2 + n_dims]
            .iter()
            .map(|&d| usize::from(d))
            .product();
        let desc = body + 2 + n_dims + count * ty;
        desc + 1 + usize::from(b[desc])
    };
    let mut rec: Vec<u8> = Vec::new();
    let group_id: i8 = 40;
    // Group record: name length, -id, name, next offset, description length.
    rec.extend([5u8, (-group_id) as u8]);
    rec.extend(b"TRIAL");
    rec.extend(3i16.to_le_bytes());
    rec.push(0);
    for (k, (name, v)) in [
        ("ACTUAL_START_FIELD", [1u16, 0]),
        ("ACTUAL_END_FIELD", [lo, hi]),
    ]
    .iter()
    .enumerate()
    {
        rec.extend([name.len() as u8, group_id as u8]);
        rec.extend(name.as_bytes());
        let body_len = 1 + 1 + 1 + 4 + 1; // type, n_dims, dim, 2 words, description length
        let next: i16 = if k == 1 { 0 } else { (2 + body_len) as i16 };
        rec.extend(next.to_le_bytes());
        rec.extend([2u8, 1, 2]);
        rec.extend(v[0].to_le_bytes());
        rec.extend(v[1].to_le_bytes());
        rec.push(0);
    }
    assert!(
        record_end + rec.len() + 2 <= end,
        "no room for the TRIAL group in the parameter section of the seed"
    );
    let next = (record_end - last_off_pos) as i16;
    b[last_off_pos..last_off_pos + 2].copy_from_slice(&next.to_le_bytes());
    b[record_end..record_end + rec.len()].copy_from_slice(&rec);
}

#[test]
fn c3d_count_fields_never_panic_or_overallocate() {
    let seed = c3d_bytes(&c3d_seed(), &WriteOptions::default()).unwrap();
    let mut report = Report::default();
    let values: [u16; 6] = [0, 1, 2, 0x7FFF, 0x8000, 0xFFFF];
    // Header words (1-based, 16-bit): 2 points, 3 analog values per frame, 4 first frame,
    // 5 last frame, 6 max gap, 9 data block, 10 samples per frame; 150/152 event counts.
    for word in [2usize, 3, 4, 5, 6, 9, 10, 150, 152] {
        for v in values {
            let mut b = seed.clone();
            set_u16(&mut b, 2 * (word - 1), v);
            check(&mut report, "c3d header", parse_c3d_file, &b);
        }
    }
    let params = [
        ("POINT", "USED"),
        ("POINT", "FRAMES"),
        ("POINT", "DATA_START"),
        ("ANALOG", "USED"),
        ("FORCE_PLATFORM", "USED"),
        ("FORCE_PLATFORM", "CHANNEL"),
        ("EVENT", "USED"),
    ];
    for (g, n) in params {
        let Some((at, size)) = param_data_offset(&seed, g, n) else {
            panic!("the seed has no {g}:{n}");
        };
        for v in values {
            let mut b = seed.clone();
            if size == 2 {
                set_u16(&mut b, at, v);
            } else {
                b[at] = v as u8;
            }
            check(&mut report, &format!("c3d {g}:{n}"), parse_c3d_file, &b);
        }
    }
    assert_clean(&report, "c3d count fields", true);
}

/// A header that runs to 65535 frames with TRIAL:ACTUAL_END_FIELD claiming 2^31 frames (as
/// long files do) over a file of a few kB: an error before anything of that size is
/// allocated, whether or not anything is stored per frame.
#[test]
fn c3d_claiming_2_pow_31_frames_errors_before_allocating() {
    for with_data in [true, false] {
        let mut d = c3d_seed();
        if !with_data {
            d.markers.names.clear();
            d.markers.positions.clear();
            d.residuals.clear();
            d.analog = Analogs::empty(d.markers.rate);
            d.force_plates.clear();
        }
        let mut b = c3d_bytes(&d, &WriteOptions::default()).unwrap();
        set_u16(&mut b, 2 * 3, 1); // first frame
        set_u16(&mut b, 2 * 4, 0xFFFF); // last frame: saturated
        // POINT:FRAMES as large as it goes.
        let (at, size) = param_data_offset(&b, "POINT", "FRAMES").unwrap();
        assert_eq!(size, 2);
        set_u16(&mut b, at, 0xFFFF);
        let mut report = Report::default();
        check(&mut report, "c3d 65535 frames", parse_c3d_file, &b);
        // TRIAL:ACTUAL_END_FIELD = 2^31 (words lo = 0, hi = 0x8000).
        append_trial_group(&mut b, 0, 0x8000);
        let p = parse_c3d_parameters(&b, Path::new(P)).unwrap();
        let end = p.get("TRIAL", "ACTUAL_END_FIELD").unwrap().unsigned_ints();
        assert_eq!(end[0] + (end[1] << 16), 1 << 31);
        let r = run_one(parse_c3d_file, &b).unwrap();
        assert!(!r.accepted || !with_data, "2^31 frames of data accepted");
        assert!(
            r.largest < 64 * b.len() + (4 << 20),
            "allocated {} bytes for a {}-byte file",
            r.largest,
            b.len()
        );
        assert_clean(&report, "c3d 2^31 frames", false);
        match parse_c3d(&b, Path::new(P)) {
            Err(e) if with_data => assert!(e.to_string().contains("truncated"), "{e}"),
            Err(_) => {}
            Ok(d) => assert!(!with_data && d.markers.n_frames() <= 65536),
        }
    }
}
