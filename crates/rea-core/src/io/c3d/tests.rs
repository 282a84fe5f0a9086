#![allow(clippy::unwrap_used)]

//! Unit tests of the C3D reader and writer on hand-patched bytes (the integration tests in
//! tests/rust/c3d.rs cover round trips, closed forms, robustness and ezc3d).

use std::path::Path;

use super::*;
use crate::io::trc::Markers;

/// Two markers, two analog channels at 2 samples per frame, 3 frames, no plates.
fn small() -> C3dData {
    C3dData {
        markers: Markers {
            names: vec!["A".into(), "B".into()],
            rate: 50.0,
            camera_rate: 50.0,
            time: vec![0.0, 0.02, 0.04],
            frame_numbers: vec![1, 2, 3],
            positions: vec![
                0.1,
                0.2,
                0.3,
                1.0,
                1.1,
                1.2, //
                0.1,
                0.2,
                0.3,
                f64::NAN,
                f64::NAN,
                f64::NAN, //
                0.1,
                0.2,
                0.3,
                1.0,
                1.1,
                1.2,
            ],
            original_units: "mm".into(),
            orig_data_rate: 50.0,
            orig_data_start_frame: 1,
            orig_num_frames: 3,
            file_name: String::new(),
        },
        residuals: vec![1.0, 2.0, 1.0, -1.0, 1.0, 2.0],
        analog: Analogs {
            labels: vec!["a1".into(), "a2".into()],
            units: vec!["V".into(), "V".into()],
            descriptions: vec![String::new(); 2],
            rate: 100.0,
            time: (0..6).map(|k| k as f64 / 100.0).collect(),
            data: (0..12).map(|k| k as f64 * 0.5).collect(),
        },
        force_plates: Vec::new(),
        events: Vec::new(),
    }
}

fn bytes_of(d: &C3dData, storage: PointStorage) -> Vec<u8> {
    c3d_bytes(
        d,
        &WriteOptions {
            processor: Processor::Intel,
            storage,
        },
    )
    .unwrap()
}

/// Byte offset of the values of parameter `group:name` in `b`.
fn value_offset(b: &[u8], group: &str, name: &str) -> usize {
    let p = parse_c3d_parameters(b, Path::new("t.c3d")).unwrap();
    let q = p.get(group, name).unwrap();
    q.offset + 2 + q.name.len() + 2 + 2 + q.dims.len()
}

fn data_offset(b: &[u8]) -> usize {
    (usize::from(u16::from_le_bytes([b[16], b[17]])) - 1) * 512
}

#[test]
fn residual_is_the_low_byte_of_the_fourth_word_as_the_c3d_guide_defines() {
    // The guide's example: word 0x3E10 = cameras 2-6 (high byte), residual 0x10 (low byte).
    for storage in [PointStorage::Integer, PointStorage::Float] {
        let mut b = bytes_of(&small(), storage);
        let scale = parse_c3d_parameters(&b, Path::new("t.c3d"))
            .unwrap()
            .get("POINT", "SCALE")
            .unwrap()
            .first_number()
            .unwrap()
            .abs();
        let at = data_offset(&b);
        match storage {
            PointStorage::Integer => b[at + 6..at + 8].copy_from_slice(&0x3E10u16.to_le_bytes()),
            PointStorage::Float => {
                b[at + 12..at + 16].copy_from_slice(&(f32::from(0x3E10u16)).to_le_bytes())
            }
        }
        let d = parse_c3d(&b, Path::new("t.c3d")).unwrap();
        assert_eq!(d.residuals[0], 16.0 * scale, "{storage:?}");
        assert!(d.markers.positions[0].is_finite());
        assert!(d.markers.positions[9].is_nan() && d.residuals[3] == -1.0);
    }
}

#[test]
fn analog_offsets_are_signed_and_subtracted_before_scaling() {
    let d = small();
    let mut b = bytes_of(&d, PointStorage::Float);
    let at = value_offset(&b, "ANALOG", "OFFSET");
    b[at..at + 2].copy_from_slice(&(-7i16).to_le_bytes());
    let at = value_offset(&b, "ANALOG", "GEN_SCALE");
    b[at..at + 4].copy_from_slice(&2.0f32.to_le_bytes());
    let r = parse_c3d(&b, Path::new("t.c3d")).unwrap();
    for (k, (got, raw)) in r.analog.data.iter().zip(&d.analog.data).enumerate() {
        let expected = if k % 2 == 0 {
            (raw + 7.0) * 2.0
        } else {
            raw * 2.0
        };
        assert_eq!(*got, expected, "sample value {k}");
    }
}

#[test]
fn parameter_records_must_point_forward() {
    let mut b = bytes_of(&small(), PointStorage::Float);
    // First record (group POINT): name length 5 at 512+4, next-record offset after the name.
    let at = 512 + 4 + 2 + 5;
    b[at..at + 2].copy_from_slice(&(-20i16).to_le_bytes());
    let e = parse_c3d(&b, Path::new("t.c3d")).unwrap_err();
    assert!(e.to_string().contains("points backwards"), "{e}");
    // An offset of 0 ends the section early: the file then lacks its parameters but reads.
    b[at..at + 2].copy_from_slice(&0i16.to_le_bytes());
    let d = parse_c3d(&b, Path::new("t.c3d")).unwrap();
    assert_eq!(d.markers.names, ["Point1", "Point2"]);
}

#[test]
fn names_are_made_unique_and_non_empty() {
    let names = unique_names(
        vec![
            "A ".into(),
            "".into(),
            "A".into(),
            "A".into(),
            "B\tC".into(),
        ],
        "Point",
    );
    assert_eq!(names, ["A", "Point2", "A_2", "A_3", "B C"]);
}

/// BTS labels its points `r asis`, `l heel`: names OpenSim refuses for a marker (and a
/// ScaleTool `MarkerPair` cannot hold), so no marker set could name them. Read as OpenSim
/// names since issue 13 (before: `r asis` as written).
#[test]
fn regression_point_labels_are_read_as_opensim_marker_names() {
    let mut d = small();
    d.markers.names = vec!["r asis".into(), "l/heel*1+".into()];
    let b = bytes_of(&d, PointStorage::Float);
    let read = parse_c3d(&b, Path::new("t.c3d")).unwrap();
    assert_eq!(read.markers.names, ["r_asis", "l_heel_1_"]);
    // Renamed labels stay unique.
    d.markers.names = vec!["r asis".into(), "r_asis".into()];
    let read = parse_c3d(&bytes_of(&d, PointStorage::Float), Path::new("t.c3d")).unwrap();
    assert_eq!(read.markers.names, ["r_asis", "r_asis_2"]);
}

#[test]
fn units_other_than_lengths_are_unsupported() {
    let mut b = bytes_of(&small(), PointStorage::Float);
    let at = value_offset(&b, "POINT", "UNITS");
    b[at..at + 2].copy_from_slice(b"in");
    let e = parse_c3d(&b, Path::new("t.c3d")).unwrap_err();
    assert!(matches!(e, crate::Error::Unsupported { .. }), "{e}");
}

/// A Kistler (type 3) plate's centre-of-pressure correction coefficients `P0..P11` as a
/// file in mm holds them (`FORCE_PLATFORM:FPCOPPOLY`), chosen so that at the uncorrected
/// COP (x, y) = (100, 200) mm each term moves the COP by its own amount, in mm: dx's terms
/// `P0 y^4 x^3 .. P5 x` by 0.001, 0.002, 0.004, 0.008, 0.016, 0.032 (dx = 0.063) and dy's
/// `P6 x^4 y^3 .. P11 y` by -0.1, 0.2, -0.4, 0.8, -1.6, 3.2 (dy = 2.1), so a coefficient
/// read into the wrong place changes the result.
const KISTLER_POLY_MM: [f64; 12] = [
    6.25e-19, 5e-14, 4e-9, 5e-14, 4e-9, 3.2e-4, -1.25e-16, 2.5e-12, -5e-8, 4e-11, -8e-7, 0.016,
];

/// [`KISTLER_POLY_MM`] for lengths in metres, converted by hand (x 1000^(degree - 1)).
const KISTLER_POLY_M: [f64; 12] = [
    0.625, 0.05, 0.004, 0.05, 0.004, 3.2e-4, -125.0, 2.5, -0.05, 40.0, -0.8, 0.016,
];

/// One type-3 plate aligned with the lab (plate axes = lab axes, centre (0.5, 0.3, 0) m,
/// Kistler origin a, b, az0 = 210, 350, -53 mm) under a constant load: force (40, -60, 800)
/// N applied so that the uncorrected COP is (100, 200) mm from the centre and the moment
/// about the centre has a normal component of 5 N m; the eight channels are solved from
/// the Kistler relations (`force_plate` module docs).
fn kistler_trial(cop_poly: Option<[f64; 12]>) -> C3dData {
    let (a, b, az0) = (0.21, 0.35, -0.053);
    let f = [40.0, -60.0, 800.0];
    let (x, y) = (0.1, 0.2);
    let m_c = [y * f[2], -x * f[2], 5.0];
    // The moment about the sensor origin: m = m_c - f x (0, 0, az0).
    let m = [m_c[0] - f[1] * az0, m_c[1] + f[0] * az0, m_c[2]];
    // Sensors 1-4 sit at (+a, +b), (-a, +b), (-a, -b), (+a, -b): each carries a quarter of
    // f.z plus its share of m.x / b (the +b pair) and m.y / a (the -a pair); the normal
    // moment comes from the x shear pair.
    let fz = [(1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)]
        .map(|(sx, sy)| (f[2] + sx * m[0] / b + sy * m[1] / a) / 4.0);
    let shear_x = [-1.0, 1.0].map(|s| f[0] / 2.0 + s * m[2] / (2.0 * b));
    let ch = [
        shear_x[0],
        shear_x[1],
        f[1] / 2.0,
        f[1] / 2.0,
        fz[0],
        fz[1],
        fz[2],
        fz[3],
    ];
    let mut d = small();
    d.analog.labels = ["Fx12", "Fx34", "Fy14", "Fy23", "Fz1", "Fz2", "Fz3", "Fz4"]
        .map(String::from)
        .to_vec();
    d.analog.units = vec!["N".into(); 8];
    d.analog.descriptions = vec![String::new(); 8];
    d.analog.data = (0..6).flat_map(|_| ch).collect();
    let (cx, cy, w, l) = (0.5, 0.3, 0.2, 0.3);
    d.force_plates = vec![ForcePlate {
        plate_type: 3,
        corners: [
            [cx + w, cy + l, 0.0],
            [cx - w, cy + l, 0.0],
            [cx - w, cy - l, 0.0],
            [cx + w, cy - l, 0.0],
        ],
        origin: [a, b, az0],
        channels: (0..8).collect(),
        cal_matrix: None,
        cop_poly,
    }];
    d
}

/// Asserts every sample of plate output `o` has COP `cop` (m, lab) and free moment
/// (0, 0, `tz`) N m, and the uncorrected force and moment about the centre.
fn expect_kistler(o: &PlateOutput, cop: [f64; 3], tz: f64) {
    assert_eq!(o.n_samples(), 6);
    for i in 0..6 {
        let at = |v: &[f64]| [v[3 * i], v[3 * i + 1], v[3 * i + 2]];
        for (got, want, what) in [
            (at(&o.force), [40.0, -60.0, 800.0], "force"),
            (
                at(&o.moment_at_centre),
                [160.0, -80.0, 5.0],
                "moment at centre",
            ),
            (at(&o.cop), cop, "centre of pressure"),
            (at(&o.free_moment), [0.0, 0.0, tz], "free moment"),
        ] {
            for (g, w) in got.iter().zip(want) {
                assert!(
                    (g - w).abs() < 1e-11,
                    "sample {i} {what}: {got:?} vs {want:?}"
                );
            }
        }
    }
}

/// Kistler's polynomial on a hand-computed case: COP (100, 200) mm moves by (dx, dy) =
/// (0.063, 2.1) mm to (99.937, 197.9) mm, and the free moment about it is
/// 5 + 40 * 0.1979 - (-60) * 0.099937 = 18.91222 N m (19 N m about the uncorrected COP).
#[test]
fn kistler_cop_polynomial_moves_the_cop_and_free_moment_as_computed_by_hand() {
    let d = kistler_trial(Some(KISTLER_POLY_M));
    let out = force_plate_outputs(&d).unwrap();
    expect_kistler(&out[0], [0.599937, 0.4979, 0.0], 18.91222);
    // Without a polynomial: the sensors' COP and the moment about it.
    let out = force_plate_outputs(&kistler_trial(None)).unwrap();
    expect_kistler(&out[0], [0.6, 0.5, 0.0], 19.0);
}

/// The reader applies `FORCE_PLATFORM:FPCOPPOLY` (before session 11 it ignored it, and the
/// COP of this file came out 2.1 mm off): the writer stores the coefficients in the file's
/// unit (mm, 6 x 2 x plates, as Qualisys), the reader converts them back, and a file
/// without the parameter gets no correction.
#[test]
fn regression_the_c3d_reader_applies_the_kistler_cop_polynomial() {
    let b = bytes_of(&kistler_trial(Some(KISTLER_POLY_M)), PointStorage::Float);
    let params = parse_c3d_parameters(&b, Path::new("t.c3d")).unwrap();
    let stored = params.get("FORCE_PLATFORM", "FPCOPPOLY").unwrap();
    assert_eq!(stored.dims, [6, 2, 1]);
    for (i, (v, want)) in stored.numbers().iter().zip(KISTLER_POLY_MM).enumerate() {
        assert!((v - want).abs() <= 1e-7 * want.abs(), "P{i}: {v} vs {want}");
    }
    let d = parse_c3d(&b, Path::new("t.c3d")).unwrap();
    let poly = d.force_plates[0].cop_poly.unwrap();
    for (i, (v, want)) in poly.iter().zip(KISTLER_POLY_M).enumerate() {
        assert!((v - want).abs() <= 1e-7 * want.abs(), "P{i}: {v} vs {want}");
    }
    // Corners, origin, channels and coefficients went through float32 (steps of 3e-8 m at
    // 0.5 m): the COP agrees to 0.1 um, against shifts of 63 um and 2.1 mm.
    let o = &force_plate_outputs(&d).unwrap()[0];
    assert!((o.cop[0] - 0.599937).abs() < 1e-7, "{:?}", &o.cop[..3]);
    assert!((o.cop[1] - 0.4979).abs() < 1e-7, "{:?}", &o.cop[..3]);
    assert!((o.free_moment[2] - 18.91222).abs() < 1e-6);
    // Absent: no correction, and no parameter written.
    let b = bytes_of(&kistler_trial(None), PointStorage::Float);
    let params = parse_c3d_parameters(&b, Path::new("t.c3d")).unwrap();
    assert!(params.get("FORCE_PLATFORM", "FPCOPPOLY").is_none());
    let d = parse_c3d(&b, Path::new("t.c3d")).unwrap();
    assert_eq!(d.force_plates[0].cop_poly, None);
    let o = &force_plate_outputs(&d).unwrap()[0];
    assert!((o.cop[0] - 0.6).abs() < 1e-7 && (o.cop[1] - 0.5).abs() < 1e-7);
}

#[test]
fn a_wrong_sized_or_non_finite_fpcoppoly_is_an_error_naming_it() {
    let good = bytes_of(&kistler_trial(Some(KISTLER_POLY_M)), PointStorage::Float);
    // Dimensions 6 x 2 x 1 patched to 6 x 1 x 1: 6 values for a plate that needs 12.
    let mut b = good.clone();
    let at = value_offset(&b, "FORCE_PLATFORM", "FPCOPPOLY");
    b[at - 2] = 1;
    let e = parse_c3d(&b, Path::new("t.c3d")).unwrap_err().to_string();
    for part in [
        "t.c3d",
        "FORCE_PLATFORM:FPCOPPOLY",
        "has 6 values",
        "plate 1 (type 3",
        "values 1-12",
        "USED = 1",
    ] {
        assert!(e.contains(part), "{part:?} not in: {e}");
    }
    // A NaN coefficient.
    let mut b = good;
    b[at + 4 * 7..at + 4 * 8].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = parse_c3d(&b, Path::new("t.c3d")).unwrap_err().to_string();
    assert!(
        e.contains("FORCE_PLATFORM:FPCOPPOLY") && e.contains("plate 1: coefficient P7 is NaN"),
        "{e}"
    );
    // The writer refuses one too, rather than write a file the reader refuses.
    let mut poly = KISTLER_POLY_M;
    poly[3] = f64::INFINITY;
    let e = c3d_bytes(&kistler_trial(Some(poly)), &WriteOptions::default()).unwrap_err();
    assert!(e.to_string().contains("cop_poly"), "{e}");
}
