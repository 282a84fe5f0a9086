//! C3D: rea's writer and reader agree with each other in every encoding, force-plate outputs
//! equal their closed forms, bad input gives clear errors and no input panics; and, when
//! `REA_EZC3D_PYTHON` names a Python with ezc3d, rea reads ezc3d's files as ezc3d does.
//!
//! The synthetic trial: 30 frames at 100 Hz, 4 markers in mm (one missing in frames 3-6),
//! 22 analog channels at 500 Hz, plates of type 2 (aligned), type 3 (Kistler, turned 90°)
//! and type 4 (turned 180°, non-diagonal calibration), each driven by a chosen force, centre
//! of pressure and free moment in its own frame, so every output has a closed form.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use rea_core::Error;
use rea_core::io::c3d::{
    Analogs, C3dData, Event, ForcePlate, ForcePlateSettings, PlateOutput, PointStorage, Processor,
    WriteOptions, c3d_bytes, force_plate_outputs, force_plate_outputs_with, grf_external_loads,
    grf_table, parse_c3d, read_c3d, write_c3d, write_c3d_with,
};
use rea_core::io::external_loads::contacts_from_table;
use rea_core::io::trc::Markers;

const RATE: f64 = 100.0;
const N_FRAMES: usize = 30;
const SPF: usize = 5;
const NS: usize = N_FRAMES * SPF;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rea-c3d-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

type V3 = [f64; 3];

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Plate axes in the lab as columns (x turned by `turn` degrees about lab z, z down).
fn axes(turn: f64) -> [[f64; 3]; 3] {
    let (s, c) = turn.to_radians().sin_cos();
    let x = [c, s, 0.0];
    let z = [0.0, 0.0, -1.0];
    let y = cross(z, x);
    [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
}

fn rot(r: &[[f64; 3]; 3], v: V3) -> V3 {
    std::array::from_fn(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

struct PlateSpec {
    plate_type: i32,
    centre: V3,     // m, lab
    half: [f64; 2], // m
    turn: f64,      // deg
    origin: V3,     // m, as stored
}

fn specs() -> Vec<PlateSpec> {
    vec![
        PlateSpec {
            plate_type: 2,
            centre: [0.3, 0.25, 0.0],
            half: [0.2, 0.3],
            turn: 0.0,
            origin: [0.0015, -0.002, -0.038],
        },
        PlateSpec {
            plate_type: 3,
            centre: [0.8, 0.25, 0.0],
            half: [0.2, 0.3],
            turn: 90.0,
            origin: [0.12, 0.2, -0.045],
        },
        PlateSpec {
            plate_type: 4,
            centre: [0.55, 0.9, 0.002],
            half: [0.25, 0.25],
            turn: 180.0,
            origin: [0.0, 0.0, 0.041], // positive z: the reader's sign rule flips it
        },
    ]
}

fn corners(s: &PlateSpec) -> [[f64; 3]; 4] {
    let r = axes(s.turn);
    let q = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)];
    q.map(|(sx, sy)| {
        let d = rot(&r, [sx * s.half[0], sy * s.half[1], 0.0]);
        [s.centre[0] + d[0], s.centre[1] + d[1], s.centre[2] + d[2]]
    })
}

const CAL: [[f64; 6]; 6] = [
    [500.0, 3.0, -2.0, 0.01, 0.0, 0.02],
    [-4.0, 505.0, 1.0, 0.0, 0.015, 0.0],
    [2.0, 1.0, 1000.0, 0.0, 0.0, 0.03],
    [150.0, 0.0, 0.0, 60000.0, 90.0, 0.0],
    [0.0, -120.0, 0.0, -80.0, 61000.0, 40.0],
    [0.0, 0.0, 90.0, 0.0, 55.0, 30000.0],
];

/// Force (N), COP (m) and free moment (N m) in plate `k`'s frame at sample `i`; `None` when
/// unloaded (force zero).
fn truth(k: usize, i: usize) -> Option<(V3, [f64; 2], f64)> {
    let start = 10 + 15 * k;
    let len = 100;
    if i < start || i >= start + len {
        return None;
    }
    let s = (i - start) as f64 / (len - 1) as f64;
    let pi = std::f64::consts::PI;
    let fz = -(700.0 + 40.0 * k as f64) * (pi * s).sin() - 20.0;
    let f = [
        80.0 * (2.0 * pi * s).sin(),
        -40.0 * (pi * s).sin() + 5.0,
        fz,
    ];
    let cop = [-0.12 + 0.24 * s, 0.03 * (pi * s).sin() - 0.01 * k as f64];
    Some((f, cop, 3.0 * (2.0 * pi * s).sin()))
}

/// Moment about the surface centre (plate frame) for a force, COP and free moment.
fn centre_moment(f: V3, cop: [f64; 2], tz: f64) -> V3 {
    [
        cop[1] * f[2],
        -cop[0] * f[2],
        tz - f[0] * cop[1] + f[1] * cop[0],
    ]
}

fn solve6(a: &[[f64; 6]; 6], b: [f64; 6]) -> [f64; 6] {
    // Gaussian elimination with partial pivoting (6x6, well conditioned).
    let mut m = [[0.0; 7]; 6];
    for i in 0..6 {
        m[i][..6].copy_from_slice(&a[i]);
        m[i][6] = b[i];
    }
    for c in 0..6 {
        let p = (c..6)
            .max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs()))
            .unwrap();
        m.swap(c, p);
        for r in 0..6 {
            if r != c {
                let f = m[r][c] / m[c][c];
                for j in c..7 {
                    m[r][j] -= f * m[c][j];
                }
            }
        }
    }
    std::array::from_fn(|i| m[i][6] / m[i][i])
}

/// The analog channel values of plate `k` at sample `i` (N, N mm, V).
fn plate_channels(k: usize, spec: &PlateSpec, i: usize) -> Vec<f64> {
    let (f, cop, tz) = truth(k, i).unwrap_or(([0.0; 3], [0.0; 2], 0.0));
    let mut o = spec.origin;
    if o[2] > 0.0 {
        o = o.map(|v| -v);
    }
    let mc = centre_moment(f, cop, tz);
    match spec.plate_type {
        3 => {
            let (a, b) = (o[0], o[1]);
            let m = {
                let t = cross(f, [0.0, 0.0, o[2]]);
                [mc[0] - t[0], mc[1] - t[1], mc[2] - t[2]]
            };
            let (s, p, q) = (f[2], m[0] / b, m[1] / a);
            vec![
                f[0] / 2.0 - m[2] / (2.0 * b),
                f[0] / 2.0 + m[2] / (2.0 * b),
                f[1] / 2.0,
                f[1] / 2.0,
                (s + p - q) / 4.0,
                (s + p + q) / 4.0,
                (s - p + q) / 4.0,
                (s - p - q) / 4.0,
            ]
        }
        t => {
            let fo = cross(f, o);
            let m_nmm = [
                (mc[0] - fo[0]) * 1000.0,
                (mc[1] - fo[1]) * 1000.0,
                (mc[2] - fo[2]) * 1000.0,
            ];
            let v = [f[0], f[1], f[2], m_nmm[0], m_nmm[1], m_nmm[2]];
            if t == 4 {
                solve6(&CAL, v).to_vec()
            } else {
                v.to_vec()
            }
        }
    }
}

fn synthetic() -> C3dData {
    let names: Vec<String> = ["RASI", "LASI", "RHEE", "LHEE"].map(String::from).to_vec();
    let nm = names.len();
    let mut positions = Vec::new();
    let mut residuals = Vec::new();
    for f in 0..N_FRAMES {
        let t = f as f64 / RATE;
        for m in 0..nm {
            if m == 3 && (3..7).contains(&f) {
                positions.extend([f64::NAN; 3]);
                residuals.push(-1.0);
            } else {
                positions.extend([
                    0.2 + 1.2 * t + 0.04 * m as f64,
                    0.25 + 0.09 * m as f64 + 0.015 * (6.0 * t + m as f64).sin(),
                    0.95 - 0.18 * m as f64,
                ]);
                residuals.push(0.25 * (m + 1) as f64);
            }
        }
    }
    let markers = Markers {
        names,
        rate: RATE,
        camera_rate: RATE,
        time: (0..N_FRAMES).map(|f| f as f64 / RATE).collect(),
        frame_numbers: (1..=N_FRAMES as i64).collect(),
        positions,
        original_units: "mm".into(),
        orig_data_rate: RATE,
        orig_data_start_frame: 1,
        orig_num_frames: N_FRAMES as i64,
        file_name: "synthetic.c3d".into(),
    };
    let specs = specs();
    let mut labels = Vec::new();
    let mut units = Vec::new();
    let mut plates = Vec::new();
    for (k, s) in specs.iter().enumerate() {
        let n = if s.plate_type == 3 { 8 } else { 6 };
        let first = labels.len();
        for j in 0..n {
            labels.push(format!("FP{}_{}", k + 1, j + 1));
            units.push(
                match (s.plate_type, j) {
                    (2, 0..=2) | (3, _) => "N",
                    (2, _) => "Nmm",
                    _ => "V",
                }
                .to_string(),
            );
        }
        plates.push(ForcePlate {
            plate_type: s.plate_type,
            corners: corners(s),
            origin: s.origin,
            channels: (first..first + n).collect(),
            cal_matrix: (s.plate_type == 4).then_some(CAL),
            cop_poly: None,
        });
    }
    let nc = labels.len();
    let mut data = Vec::with_capacity(NS * nc);
    for i in 0..NS {
        for (k, s) in specs.iter().enumerate() {
            data.extend(plate_channels(k, s, i));
        }
    }
    let ar = RATE * SPF as f64;
    let analog = Analogs {
        descriptions: vec![String::new(); nc],
        labels,
        units,
        rate: ar,
        time: (0..NS).map(|i| i as f64 / ar).collect(),
        data,
    };
    C3dData {
        markers,
        residuals,
        analog,
        force_plates: plates,
        events: vec![
            Event {
                context: "Right".into(),
                label: "Foot Strike".into(),
                time: 0.05,
            },
            Event {
                context: "Left".into(),
                label: "Foot Off".into(),
                time: 0.22,
            },
        ],
    }
}

/// Relative closeness for values stored as 4-byte floats.
fn close(a: f64, b: f64, scale: f64, what: &str) {
    assert!(
        (a.is_nan() && b.is_nan()) || (a - b).abs() <= 2e-6 * scale,
        "{what}: {a} vs {b} (scale {scale})"
    );
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter()
        .filter(|x| x.is_finite())
        .fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn write_then_read_gives_the_trial_back_in_every_encoding() {
    let d = synthetic();
    let dir = temp_dir("roundtrip");
    let path = dir.join("t.c3d");
    write_c3d(&path, &d).unwrap();
    let back = read_c3d(&path).unwrap();
    let m = &back.markers;
    assert_eq!(m.names, d.markers.names);
    assert_eq!(m.original_units, "mm");
    assert_eq!(m.frame_numbers, d.markers.frame_numbers);
    assert_eq!(m.time, d.markers.time);
    assert_eq!(m.rate, RATE);
    for (a, b) in m.positions.iter().zip(&d.markers.positions) {
        close(*a, *b, 1.0, "position");
    }
    for (a, b) in back.residuals.iter().zip(&d.residuals) {
        // Residuals are stored on the POINT:SCALE grid (a power of two near max/32000 mm).
        assert!((a - b).abs() <= 0.04, "residual {a} vs {b}");
        assert_eq!(*a < 0.0, *b < 0.0);
    }
    let a = &back.analog;
    assert_eq!(a.labels, d.analog.labels);
    assert_eq!(a.units, d.analog.units);
    assert_eq!(a.rate, 500.0);
    assert_eq!(a.time, d.analog.time);
    for j in 0..a.n_channels() {
        let (x, y) = (a.channel(j), d.analog.channel(j));
        let s = max_abs(&y);
        for (p, q) in x.iter().zip(&y) {
            close(*p, *q, s, "analog");
        }
    }
    assert_eq!(back.force_plates.len(), 3);
    for (p, q) in back.force_plates.iter().zip(&d.force_plates) {
        assert_eq!(p.plate_type, q.plate_type);
        assert_eq!(p.channels, q.channels);
        for (c, e) in p.corners.iter().flatten().zip(q.corners.iter().flatten()) {
            close(*c, *e, 1.0, "corner");
        }
        assert_eq!(p.cal_matrix.is_some(), q.cal_matrix.is_some());
    }
    assert_eq!(back.events.len(), 2);
    assert_eq!(back.events[1].label, "Foot Off");
    assert_eq!(back.events[1].context, "Left");
    close(back.events[1].time, 0.22, 1.0, "event time");

    // What was read once is written and read back exactly.
    let path2 = dir.join("t2.c3d");
    write_c3d(&path2, &back).unwrap();
    let again = read_c3d(&path2).unwrap();
    assert_eq!(again.markers.positions.len(), back.markers.positions.len());
    let same = |x: &[f64], y: &[f64]| {
        x.len() == y.len()
            && x.iter()
                .zip(y)
                .all(|(a, b)| a == b || (a.is_nan() && b.is_nan()))
    };
    assert!(same(&again.markers.positions, &back.markers.positions));
    assert!(same(&again.residuals, &back.residuals));
    assert!(same(&again.analog.data, &back.analog.data));
    assert_eq!(again.force_plates, back.force_plates);
    assert_eq!(again.events, back.events);

    // DEC and MIPS floats hold the same values as Intel floats, bit for bit.
    for processor in [Processor::Dec, Processor::Mips] {
        let p = dir.join(format!("{processor:?}.c3d"));
        write_c3d_with(
            &p,
            &back,
            &WriteOptions {
                processor,
                storage: PointStorage::Float,
            },
        )
        .unwrap();
        let r = read_c3d(&p).unwrap();
        assert!(
            same(&r.markers.positions, &back.markers.positions),
            "{processor:?}"
        );
        assert!(same(&r.residuals, &back.residuals), "{processor:?}");
        assert!(same(&r.analog.data, &back.analog.data), "{processor:?}");
        assert_eq!(r.force_plates, back.force_plates, "{processor:?}");
        assert_eq!(r.events, back.events, "{processor:?}");
    }

    // Integer storage: points on a grid of max/32000, analogs per channel likewise.
    for processor in [Processor::Intel, Processor::Dec, Processor::Mips] {
        let p = dir.join(format!("int-{processor:?}.c3d"));
        let opts = WriteOptions {
            processor,
            storage: PointStorage::Integer,
        };
        write_c3d_with(&p, &d, &opts).unwrap();
        let r = read_c3d(&p).unwrap();
        let grid = max_abs(&d.markers.positions) / 32000.0 * 2.0; // power of two above
        for (a, b) in r.markers.positions.iter().zip(&d.markers.positions) {
            assert!(
                (a.is_nan() && b.is_nan()) || (a - b).abs() <= grid,
                "{processor:?} int position {a} vs {b}"
            );
        }
        for j in 0..d.analog.n_channels() {
            let y = d.analog.channel(j);
            let g = max_abs(&y) / 32000.0 * 2.0;
            for (a, b) in r.analog.channel(j).iter().zip(&y) {
                assert!((a - b).abs() <= g, "{processor:?} int analog {a} vs {b}");
            }
        }
        // The same integers read from any processor give the same numbers.
        let intel = read_c3d(&dir.join("int-Intel.c3d"));
        if let Ok(intel) = intel {
            assert!(same(&r.markers.positions, &intel.markers.positions));
            assert!(same(&r.analog.data, &intel.analog.data));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn expect_plate(o: &PlateOutput, k: usize, spec: &PlateSpec, tol_force: f64) {
    let r = axes(spec.turn);
    let centre = spec.centre;
    for i in 0..o.n_samples() {
        let got = |v: &[f64]| -> V3 { [v[3 * i], v[3 * i + 1], v[3 * i + 2]] };
        match truth(k, i) {
            Some((f, cop, tz)) => {
                let ef = rot(&r, f);
                let mc = rot(&r, centre_moment(f, cop, tz));
                let ecop = {
                    let c = rot(&r, [cop[0], cop[1], 0.0]);
                    [c[0] + centre[0], c[1] + centre[1], c[2] + centre[2]]
                };
                let et = rot(&r, [0.0, 0.0, tz]);
                let cf = cross(centre, ef);
                let elab = [mc[0] + cf[0], mc[1] + cf[1], mc[2] + cf[2]];
                for c in 0..3 {
                    assert!(
                        (got(&o.force)[c] - ef[c]).abs() < tol_force,
                        "plate {} force",
                        k + 1
                    );
                    assert!((got(&o.moment_at_centre)[c] - mc[c]).abs() < 1e-3);
                    assert!((got(&o.moment_at_lab_origin)[c] - elab[c]).abs() < 1e-3);
                    if f[2].abs() >= 10.0 {
                        assert!(
                            (got(&o.cop)[c] - ecop[c]).abs() < 1e-5,
                            "plate {} cop",
                            k + 1
                        );
                        assert!((got(&o.free_moment)[c] - et[c]).abs() < 1e-3);
                    }
                }
            }
            None => {
                assert!(got(&o.force).iter().all(|v| v.abs() < 1e-9));
                assert!(
                    got(&o.cop).iter().all(|v| v.is_nan()),
                    "unloaded COP is NaN"
                );
                assert!(got(&o.free_moment).iter().all(|v| v.is_nan()));
            }
        }
    }
    for c in 0..3 {
        assert!((o.centre[c] - centre[c]).abs() < 1e-7);
    }
}

#[test]
fn force_plate_outputs_equal_their_closed_forms_for_types_2_3_and_4() {
    let d = synthetic();
    // Straight from the in-memory trial (f64), then after a file round trip (f32).
    let outputs = force_plate_outputs(&d).unwrap();
    assert_eq!(outputs.len(), 3);
    for (k, (o, s)) in outputs.iter().zip(specs().iter()).enumerate() {
        assert_eq!(o.plate, k + 1);
        assert_eq!(o.plate_type, s.plate_type);
        expect_plate(o, k, s, 1e-6);
    }
    let back = parse_c3d(
        &c3d_bytes(&d, &WriteOptions::default()).unwrap(),
        Path::new("mem.c3d"),
    )
    .unwrap();
    for (k, (o, s)) in force_plate_outputs(&back)
        .unwrap()
        .iter()
        .zip(specs().iter())
        .enumerate()
    {
        expect_plate(o, k, s, 2e-3);
    }
    // The threshold is a setting.
    let strict = ForcePlateSettings { cop_min_force: 1e9 };
    let o = force_plate_outputs_with(&d, &strict).unwrap();
    assert!(o[0].cop.iter().all(|v| v.is_nan()));
    assert!(
        force_plate_outputs_with(
            &d,
            &ForcePlateSettings {
                cop_min_force: -1.0
            }
        )
        .is_err()
    );
}

#[test]
fn grf_table_and_external_loads_follow_opensim_naming() {
    let d = synthetic();
    let outputs = force_plate_outputs(&d).unwrap();
    let table = grf_table(&outputs).unwrap();
    assert_eq!(table.n_rows(), NS);
    assert_eq!(table.n_cols(), 27);
    assert_eq!(table.labels[0], "1_ground_force_vx");
    assert_eq!(table.labels[5], "1_ground_force_pz");
    assert_eq!(table.labels[6], "2_ground_force_vx");
    assert_eq!(table.labels[18], "1_ground_torque_x");
    assert_eq!(table.labels[26], "3_ground_torque_z");
    let loads = grf_external_loads(
        &outputs,
        &[Some("calcn_r".into()), None, Some("calcn_l".into())],
        Some("grf.mot"),
    );
    assert_eq!(loads.forces[0].applied_to_body, "calcn_r");
    assert_eq!(loads.forces[1].applied_to_body, "plate2");
    assert_eq!(
        loads.forces[2].force_identifier.as_deref(),
        Some("3_ground_force_v")
    );
    let contacts = contacts_from_table(&loads, &table).unwrap();
    assert_eq!(contacts.contacts.len(), 3);
    let c = contacts.contact("plate1").unwrap();
    // Loaded sample: the contact holds the plate's force, COP and free moment.
    let i = 50;
    for k in 0..3 {
        assert_eq!(c.force[i][k], outputs[0].force[3 * i + k]);
        assert_eq!(c.point[i][k], outputs[0].cop[3 * i + k]);
        assert_eq!(c.moment[i][k], outputs[0].free_moment[3 * i + k]);
    }
    // Unloaded sample: zeros, not NaN.
    assert!(c.force[0].iter().chain(&c.point[0]).all(|v| *v == 0.0));
    let dir = temp_dir("grf");
    table.write(&dir.join("grf.mot")).unwrap();
    loads.write(&dir.join("grf.xml")).unwrap();
    let t2 = rea_core::io::storage::Table::read(&dir.join("grf.mot")).unwrap();
    assert_eq!(t2.labels, table.labels);
    std::fs::remove_dir_all(&dir).ok();
}

fn message(e: &Error) -> String {
    e.to_string()
}

/// Sets a little-endian u16 header word (1-based).
fn set_word(b: &mut [u8], word: usize, v: u16) {
    b[2 * (word - 1)..2 * word].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn bad_input_gives_clear_errors() {
    let d = synthetic();
    let good = c3d_bytes(&d, &WriteOptions::default()).unwrap();
    let p = Path::new("bad.c3d");

    let e = parse_c3d(&good[..300], p).unwrap_err();
    assert!(
        message(&e).contains("truncated") && message(&e).contains("512"),
        "{e}"
    );
    let e = parse_c3d(&good[..good.len() - 600], p).unwrap_err();
    assert!(
        message(&e).contains("file truncated: the header declares 30 frames"),
        "{e}"
    );
    let mut b = good.clone();
    b[1] = 0x51;
    assert!(message(&parse_c3d(&b, p).unwrap_err()).contains("not a C3D file"));
    let mut b = good.clone();
    b[512 + 3] = 99;
    assert!(message(&parse_c3d(&b, p).unwrap_err()).contains("unknown processor type 99"));

    // A header claiming 65535 points x 65535 frames in a small file: an error, no allocation.
    let mut b = good.clone();
    set_word(&mut b, 2, 65535);
    set_word(&mut b, 5, 65535);
    let t = Instant::now();
    let e = parse_c3d(&b, p).unwrap_err();
    assert!(message(&e).contains("file truncated"), "{e}");
    assert!(t.elapsed() < Duration::from_secs(1));

    // Unsupported plate types: the file reads, the outputs say which plate and type.
    for bad_type in [1, 5, 7, 21] {
        let mut d2 = d.clone();
        d2.force_plates[1].plate_type = bad_type;
        d2.force_plates[1].channels.truncate(6);
        let back = parse_c3d(&c3d_bytes(&d2, &WriteOptions::default()).unwrap(), p).unwrap();
        let e = force_plate_outputs(&back).unwrap_err();
        assert!(matches!(e, Error::Unsupported { .. }), "{e}");
        assert!(
            message(&e).contains(&format!("force plate 2: FORCE_PLATFORM:TYPE {bad_type}")),
            "{e}"
        );
    }
    // Type 4 without a calibration matrix.
    let mut d2 = d.clone();
    d2.force_plates[2].cal_matrix = None;
    let e = force_plate_outputs(&d2).unwrap_err();
    assert!(message(&e).contains("CAL_MATRIX"), "{e}");
    // Degenerate corners.
    let mut d2 = d.clone();
    d2.force_plates[0].corners = [[0.0; 3]; 4];
    assert!(message(&force_plate_outputs(&d2).unwrap_err()).contains("CORNERS"));
    // A channel outside the analog channels: caught when writing and when reading.
    let mut d2 = d.clone();
    d2.force_plates[0].channels[0] = 99;
    assert!(c3d_bytes(&d2, &WriteOptions::default()).is_err());
    assert!(force_plate_outputs(&d2).is_err());
    // Analog rate not a multiple of the point rate.
    let mut d2 = d.clone();
    d2.analog.rate = 512.5;
    assert!(message(&c3d_bytes(&d2, &WriteOptions::default()).unwrap_err()).contains("multiple"));
}

/// xorshift64*: a tiny fixed-seed generator for the mutation loop.
fn next(state: &mut u64) -> u64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    state.wrapping_mul(0x2545_F491_4F6C_DD1D)
}

#[test]
fn no_truncation_or_mutation_panics_or_hangs() {
    let d = synthetic();
    let good = c3d_bytes(&d, &WriteOptions::default()).unwrap();
    let p = Path::new("fuzz.c3d");
    let t = Instant::now();
    let mut accepted = 0;
    for cut in 0..good.len() {
        if parse_c3d(&good[..cut], p).is_ok() {
            accepted += 1;
        }
    }
    // Only the zero padding after the last frame may go.
    assert!(accepted < 512, "{accepted} truncations accepted");
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut results = [0usize; 2];
    for round in 0..4000 {
        let mut b = good.clone();
        // Mutations aimed at the header and parameters half the time, anywhere otherwise.
        let span = if round % 2 == 0 { 3 * 512 } else { b.len() };
        for _ in 0..1 + next(&mut state) % 6 {
            let i = (next(&mut state) as usize) % span.min(b.len());
            b[i] = next(&mut state) as u8;
        }
        let r = parse_c3d(&b, p);
        results[usize::from(r.is_ok())] += 1;
        if let Ok(data) = r {
            let _ = force_plate_outputs(&data);
            let _ = c3d_bytes(&data, &WriteOptions::default());
        }
    }
    assert!(results[0] > 0 && results[1] > 0, "{results:?}");
    assert!(
        t.elapsed() < Duration::from_secs(60),
        "took {:?}",
        t.elapsed()
    );
}

/// rea reads ezc3d's files as ezc3d does (runs when REA_EZC3D_PYTHON is set).
#[test]
fn ezc3d_files_read_as_ezc3d_reads_them() {
    let Some(python) = std::env::var_os("REA_EZC3D_PYTHON") else {
        eprintln!(
            "SKIPPED: set REA_EZC3D_PYTHON to a Python with ezc3d to compare with ezc3d \
             (tests/python/test_c3d_ezc3d.py does the same from pytest)"
        );
        return;
    };
    let dir = temp_dir("ezc3d");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/ezc3d_fixtures.py");
    let out = Command::new(python)
        .arg(&script)
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d = read_c3d(&dir.join("ezc3d_trial.c3d")).unwrap();
    let text = std::fs::read_to_string(dir.join("ezc3d_trial.json")).unwrap();
    let e: serde_json::Value = serde_json::from_str(&text).unwrap();
    let flat = |v: &serde_json::Value| -> Vec<f64> {
        fn walk(v: &serde_json::Value, out: &mut Vec<f64>) {
            match v {
                serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
                serde_json::Value::Null => out.push(f64::NAN),
                x => out.push(x.as_f64().unwrap()),
            }
        }
        let mut out = Vec::new();
        walk(v, &mut out);
        out
    };
    let worst = |a: &[f64], b: &[f64]| -> f64 {
        assert_eq!(a.len(), b.len());
        let scale = max_abs(b).max(1e-12);
        a.iter()
            .zip(b)
            .map(|(x, y)| {
                if x.is_nan() || y.is_nan() {
                    assert!(x.is_nan() && y.is_nan(), "NaN in one only: {x} vs {y}");
                    0.0
                } else {
                    (x - y).abs() / scale
                }
            })
            .fold(0.0, f64::max)
    };
    assert!(worst(&d.markers.positions, &flat(&e["points"])) < 1e-12);
    assert!(worst(&d.analog.data, &flat(&e["analogs"])) < 1e-12);
    let outputs = force_plate_outputs(&d).unwrap();
    for (k, o) in outputs.iter().enumerate() {
        let ep = &e["plates"][k];
        assert!(worst(&o.force, &flat(&ep["force"])) < 1e-12);
        assert!(worst(&o.moment_at_centre, &flat(&ep["moment"])) < 1e-12);
        // ezc3d divides by any f.z; compare where rea computes a COP.
        let (cop, tz) = (flat(&ep["center_of_pressure"]), flat(&ep["Tz"]));
        let loaded: Vec<usize> = (0..o.n_samples())
            .filter(|&i| o.cop[3 * i].is_finite())
            .collect();
        assert!(loaded.len() > 100);
        let pick = |v: &[f64]| -> Vec<f64> {
            loaded
                .iter()
                .flat_map(|&i| v[3 * i..3 * i + 3].to_vec())
                .collect()
        };
        assert!(worst(&pick(&o.cop), &pick(&cop)) < 1e-12);
        assert!(worst(&pick(&o.free_moment), &pick(&tz)) < 1e-12);
    }
    assert_eq!(d.events.len(), 3);
    std::fs::remove_dir_all(&dir).ok();
}
