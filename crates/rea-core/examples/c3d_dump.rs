//! Reads a C3D file with rea and prints what it found as JSON, or rewrites it with rea's
//! writer. Used by `tests/python/test_c3d_ezc3d.py` to compare rea with ezc3d.
//!
//! ```sh
//! cargo run --release --example c3d_dump -- dump trial.c3d [--cop-min-force 10]
//! cargo run --release --example c3d_dump -- rewrite in.c3d out.c3d [--processor dec] [--integer]
//! ```
//!
//! JSON (SI units, `null` for NaN): `markers` {names, rate, first_frame, units, positions
//! (n_frames x n_markers x 3, m), residuals (n_frames x n_markers)}, `analog` {labels, units,
//! rate, time, data (n_samples x n_channels)}, `force_plates` (as stored), `plate_outputs`
//! (force, moment_at_centre, moment_at_lab_origin, cop, free_moment: n_samples x 3; centre)
//! or `plate_error`, `events` {context, label, time}.

use std::path::Path;
use std::process::ExitCode;

use rea_core::io::c3d::{
    C3dData, ForcePlateSettings, PointStorage, Processor, WriteOptions, force_plate_outputs_with,
    read_c3d, write_c3d_with,
};
use serde_json::{Value, json};

fn rows3(v: &[f64]) -> Value {
    Value::from(
        v.chunks(3)
            .map(|c| json!(c.iter().map(|x| num(*x)).collect::<Vec<_>>()))
            .collect::<Vec<_>>(),
    )
}

fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

fn dump(d: &C3dData, settings: &ForcePlateSettings) -> Value {
    let m = &d.markers;
    let nm = m.n_markers();
    let positions: Vec<Value> = (0..m.n_frames())
        .map(|f| {
            let row = m.positions.get(3 * nm * f..3 * nm * (f + 1)).unwrap_or(&[]);
            rows3(row)
        })
        .collect();
    let residuals: Vec<Value> = d
        .residuals
        .chunks(nm.max(1))
        .map(|r| json!(r.iter().map(|x| num(*x)).collect::<Vec<_>>()))
        .collect();
    let a = &d.analog;
    let analog_rows: Vec<Value> = a
        .data
        .chunks(a.n_channels().max(1))
        .map(|r| json!(r.iter().map(|x| num(*x)).collect::<Vec<_>>()))
        .collect();
    let plates: Vec<Value> = d
        .force_plates
        .iter()
        .map(|p| {
            json!({
                "type": p.plate_type, "corners": p.corners, "origin": p.origin,
                "channels": p.channels, "cal_matrix": p.cal_matrix, "cop_poly": p.cop_poly,
            })
        })
        .collect();
    let mut out = json!({
        "markers": {
            "names": m.names, "rate": m.rate, "first_frame": m.frame_numbers.first(),
            "units": m.original_units, "time": m.time, "positions": positions,
            "residuals": residuals,
        },
        "analog": {
            "labels": a.labels, "units": a.units, "rate": a.rate, "time": a.time,
            "data": analog_rows,
        },
        "force_plates": plates,
        "events": d.events.iter().map(|e| json!({
            "context": e.context, "label": e.label, "time": e.time,
        })).collect::<Vec<_>>(),
    });
    match force_plate_outputs_with(d, settings) {
        Ok(outputs) => {
            out["plate_outputs"] = Value::from(
                outputs
                    .iter()
                    .map(|o| {
                        json!({
                            "plate": o.plate, "type": o.plate_type, "centre": o.centre,
                            "force": rows3(&o.force),
                            "moment_at_centre": rows3(&o.moment_at_centre),
                            "moment_at_lab_origin": rows3(&o.moment_at_lab_origin),
                            "cop": rows3(&o.cop), "free_moment": rows3(&o.free_moment),
                            "lab_from_plate": o.lab_from_plate,
                        })
                    })
                    .collect::<Vec<_>>(),
            );
        }
        Err(e) => out["plate_error"] = Value::from(e.to_string()),
    }
    out
}

fn run(args: &[String]) -> Result<(), String> {
    let flag = |name: &str| args.iter().position(|a| a == name);
    let value = |name: &str| flag(name).and_then(|i| args.get(i + 1)).cloned();
    match args.first().map(String::as_str) {
        Some("dump") => {
            let path = args.get(1).ok_or("dump needs a C3D path")?;
            let mut settings = ForcePlateSettings::default();
            if let Some(v) = value("--cop-min-force") {
                settings.cop_min_force = v.parse().map_err(|e| format!("--cop-min-force: {e}"))?;
            }
            let d = read_c3d(Path::new(path)).map_err(|e| e.to_string())?;
            println!("{}", dump(&d, &settings));
            Ok(())
        }
        Some("rewrite") => {
            let (Some(src), Some(dst)) = (args.get(1), args.get(2)) else {
                return Err("rewrite needs IN.c3d OUT.c3d".into());
            };
            let processor = match value("--processor").as_deref() {
                None | Some("intel") => Processor::Intel,
                Some("dec") => Processor::Dec,
                Some("mips") => Processor::Mips,
                Some(p) => return Err(format!("unknown processor '{p}'")),
            };
            let storage = if flag("--integer").is_some() {
                PointStorage::Integer
            } else {
                PointStorage::Float
            };
            let d = read_c3d(Path::new(src)).map_err(|e| e.to_string())?;
            write_c3d_with(Path::new(dst), &d, &WriteOptions { processor, storage })
                .map_err(|e| e.to_string())
        }
        _ => Err("usage: c3d_dump dump FILE.c3d | rewrite IN.c3d OUT.c3d [--processor intel|dec|mips] [--integer]".into()),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("c3d_dump: {e}");
            ExitCode::from(2)
        }
    }
}
