//! `rea convert`: a C3D trial to OpenSim files (TRC markers, GRF .mot, ExternalLoads XML).
//!
//! - `--markers out.trc`: the points in `--trc-units` (default mm, as OpenSim's examples).
//! - `--grf out.mot`: every force plate as `{k}_ground_force_v*`, `{k}_ground_force_p*`,
//!   `{k}_ground_torque_*` (k = 1, 2, ...; force N, COP m, free moment N m) at the analog
//!   rate; unloaded samples (|Fz| below `--cop-min-force`) are zeros.
//! - `--external-loads out.xml` (needs `--grf`): one ExternalForce `plate{k}` per plate
//!   reading those columns, applied to the body given by `--assign k=BODY`, else to the
//!   placeholder body `plate{k}` (OpenSim then reports an unknown body instead of silently
//!   loading a guessed foot).
//!
//! Everything is computed before anything is written; each file is written atomically.
//! Axes stay the C3D lab's unless `--z-up-to-y-up` turns a z-up lab into OpenSim's y-up
//! (x stays, y_new = z, z_new = -y).

use std::path::{Path, PathBuf};

use rea_core::io::c3d::{
    ForcePlateSettings, PlateOutput, force_plate_outputs_with, grf_external_loads, grf_table,
    read_c3d,
};

use rea_core::pipeline::load::z_up_to_y_up;

use crate::Failure;

// The arguments of `rea convert` (a `//` comment: a doc comment here would replace the
// command's help text).
#[derive(clap::Args, Debug)]
pub(crate) struct ConvertArgs {
    /// The C3D file.
    pub input: PathBuf,
    /// Write the points here as TRC.
    #[arg(long)]
    pub markers: Option<PathBuf>,
    /// Write the force plates here as an OpenSim GRF .mot (columns `{k}_ground_force_vx`,
    /// `{k}_ground_force_px`, `{k}_ground_torque_x`, ... for plate k = 1, 2, ...).
    #[arg(long)]
    pub grf: Option<PathBuf>,
    /// Write an OpenSim ExternalLoads XML reading the GRF columns here (needs --grf).
    #[arg(long)]
    pub external_loads: Option<PathBuf>,
    /// The body a plate pushes, PLATE=BODY (e.g. `--assign 1=calcn_r --assign 2=calcn_l`);
    /// unassigned plates get the placeholder body `plate{k}`.
    #[arg(long, value_name = "PLATE=BODY")]
    pub assign: Vec<String>,
    /// Smallest normal force for a centre of pressure, N (below it the plate is unloaded
    /// and its GRF columns are zero).
    #[arg(long, default_value_t = 10.0)]
    pub cop_min_force: f64,
    /// TRC units: mm, cm or m.
    #[arg(long, default_value = "mm")]
    pub trc_units: String,
    /// Turn a z-up lab into OpenSim's y-up axes (x kept, y = z, z = -y).
    #[arg(long)]
    pub z_up_to_y_up: bool,
}

/// Parses `--assign` values (`PLATE=BODY`, PLATE 1-based, also comma-separated lists) into
/// one optional body per plate.
fn parse_assign(values: &[String], n_plates: usize) -> Result<Vec<Option<String>>, Failure> {
    let mut bodies = vec![None; n_plates];
    for item in values.iter().flat_map(|v| v.split(',')) {
        let item = item.trim();
        if item.is_empty() {
            continue;
        }
        let Some((plate, body)) = item.split_once('=') else {
            return Err(Failure::input(format!(
                "--assign '{item}': expected PLATE=BODY, e.g. 1=calcn_r"
            )));
        };
        let k: usize = plate.trim().parse().map_err(|_| {
            Failure::input(format!(
                "--assign '{item}': plate '{plate}' is not a number"
            ))
        })?;
        let body = body.trim();
        if k == 0 || k > n_plates || body.is_empty() {
            return Err(Failure::input(format!(
                "--assign '{item}': the trial has force plates 1..={n_plates} and the body \
                 must be named"
            )));
        }
        if bodies[k - 1].replace(body.to_string()).is_some() {
            return Err(Failure::input(format!(
                "--assign: plate {k} assigned twice"
            )));
        }
    }
    Ok(bodies)
}

/// The GRF `<datafile>` as seen from the XML's folder: the file name when both are in the
/// same folder, otherwise the GRF path as given (absolute when it was relative elsewhere).
fn datafile_for(grf: &Path, xml: &Path) -> String {
    let parent = |p: &Path| {
        p.parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."))
    };
    let same = match (
        std::fs::canonicalize(parent(grf)),
        std::fs::canonicalize(parent(xml)),
    ) {
        (Ok(a), Ok(b)) => a == b,
        _ => parent(grf) == parent(xml),
    };
    if same {
        return grf
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
    }
    std::fs::canonicalize(parent(grf))
        .map(|d| d.join(grf.file_name().unwrap_or_default()))
        .unwrap_or_else(|_| grf.to_path_buf())
        .display()
        .to_string()
}

/// Runs `rea convert`.
pub(crate) fn convert(args: &ConvertArgs) -> Result<(), Failure> {
    if args.markers.is_none() && args.grf.is_none() && args.external_loads.is_none() {
        return Err(Failure::input(
            "nothing to convert: give --markers OUT.trc, --grf OUT.mot and/or --external-loads OUT.xml",
        ));
    }
    if args.external_loads.is_some() && args.grf.is_none() {
        return Err(Failure::input(
            "--external-loads needs --grf: the ExternalLoads reference the GRF file's columns",
        ));
    }
    if !args.assign.is_empty() && args.external_loads.is_none() {
        return Err(Failure::input(
            "--assign names the bodies of the ExternalLoads: give --external-loads too",
        ));
    }
    let data = read_c3d(&args.input)?;
    let mut files: Vec<(PathBuf, String)> = Vec::new();

    if let Some(out) = &args.markers {
        let mut m = data.markers.clone();
        if args.z_up_to_y_up {
            z_up_to_y_up(&mut m.positions);
        }
        if let Some(name) = out.file_name() {
            m.file_name = name.to_string_lossy().into_owned();
        }
        files.push((out.clone(), m.to_trc_string_in(&args.trc_units)?));
    }
    if let Some(grf) = &args.grf {
        let settings = ForcePlateSettings {
            cop_min_force: args.cop_min_force,
        };
        let mut outputs: Vec<PlateOutput> = force_plate_outputs_with(&data, &settings)?;
        if outputs.is_empty() {
            return Err(Failure::input(format!(
                "{}: no force plates (FORCE_PLATFORM:USED is 0 or absent): nothing for --grf",
                args.input.display()
            )));
        }
        if args.z_up_to_y_up {
            for o in &mut outputs {
                for v in [
                    &mut o.force,
                    &mut o.cop,
                    &mut o.free_moment,
                    &mut o.moment_at_centre,
                    &mut o.moment_at_lab_origin,
                ] {
                    z_up_to_y_up(v);
                }
                z_up_to_y_up(&mut o.centre);
            }
        }
        let mut table = grf_table(&outputs)?;
        table.name = args
            .input
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
            .replace(['\n', '='], " ");
        files.push((grf.clone(), table.to_sto_string()?));
        if let Some(xml) = &args.external_loads {
            let bodies = parse_assign(&args.assign, outputs.len())?;
            let loads = grf_external_loads(&outputs, &bodies, Some(&datafile_for(grf, xml)));
            files.push((xml.clone(), loads.to_xml_string()?));
        }
    }
    for (path, text) in &files {
        rea_core::io::write_atomic(path, text.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignments_parse_and_reject_mistakes() {
        let b = parse_assign(&["1=calcn_r,2=calcn_l".into()], 3)
            .ok()
            .unwrap_or_default();
        assert_eq!(
            b,
            [
                Some("calcn_r".to_string()),
                Some("calcn_l".to_string()),
                None
            ]
        );
        for bad in ["3=x", "0=x", "a=x", "1", "1="] {
            assert!(parse_assign(&[bad.into()], 2).is_err(), "{bad}");
        }
        assert!(parse_assign(&["1=a".into(), "1=b".into()], 2).is_err());
    }

    #[test]
    fn z_up_becomes_y_up() {
        let mut v = vec![1.0, 2.0, 3.0];
        z_up_to_y_up(&mut v);
        assert_eq!(v, [1.0, 3.0, -2.0]);
    }
}
