//! `rea scale`: OpenSim's ScaleTool from its set-up file (issue 20; rea_core::scale).

use std::path::{Path, PathBuf};

use clap::Args;
use rea_core::io::marker_set;
use rea_core::io::scale_setup::{ScaleSetup, scale_set_xml};
use rea_core::io::storage::Table;
use rea_core::scale::{ScaleOptions, scale};

use crate::Failure;

/// Scale a generic OpenSim model to a subject and place its markers (OpenSim's ScaleTool).
///
/// Writes `--out` (the scaled model with its markers placed, OpenSim's
/// MarkerPlacer/output_model_file) and beside it the scale factors (the set-up's
/// ModelScaler/output_scale_file, else `<out stem>_scale_set.xml`) and the placed marker set
/// (MarkerPlacer/output_marker_file, else `<out stem>_markers.xml`) and the static pose
/// (MarkerPlacer/output_motion_file, else `<out stem>_static.mot`, radians and metres).
#[derive(Args, Debug)]
pub(crate) struct ScaleArgs {
    /// The ScaleTool set-up (Setup_Scale.xml); file names in it are relative to its folder.
    #[arg(long)]
    setup: PathBuf,
    /// The generic model (.osim), instead of the set-up's GenericModelMaker/model_file.
    #[arg(long)]
    model: Option<PathBuf>,
    /// The static trial (.trc), instead of the set-up's marker_file (scaling and placement).
    #[arg(long = "static")]
    static_trial: Option<PathBuf>,
    /// The subject's mass, kg, instead of the set-up's <mass>.
    #[arg(long)]
    mass: Option<f64>,
    /// The scaled model to write (.osim).
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    quiet: bool,
}

/// A file named `name` (only its file name is used) beside `out`, or `<out stem><suffix>`.
fn beside(out: &Path, name: Option<&str>, suffix: &str) -> PathBuf {
    let dir = out.parent().unwrap_or(Path::new(""));
    match name.and_then(|n| Path::new(n).file_name()) {
        Some(f) if Path::new(f) != out.file_name().map(Path::new).unwrap_or(Path::new("")) => {
            dir.join(f)
        }
        _ => {
            let stem = out
                .file_stem()
                .map(|s| s.to_string_lossy())
                .unwrap_or_default();
            dir.join(format!("{stem}{suffix}"))
        }
    }
}

pub(crate) fn run(a: &ScaleArgs) -> Result<(), Failure> {
    let setup = ScaleSetup::read(&a.setup)?;
    if let Some(m) = a.mass
        && !(m.is_finite())
    {
        return Err(Failure::input(format!(
            "--mass: expected a number (kg), got {m}"
        )));
    }
    let options = ScaleOptions {
        model: a.model.clone(),
        static_trial: a.static_trial.clone(),
        mass: a.mass,
        ..Default::default()
    };
    let r = scale(&setup, &options)?;
    let scale_file = beside(
        &a.out,
        setup
            .scaler
            .as_ref()
            .and_then(|s| s.output_scale_file.as_deref()),
        "_scale_set.xml",
    );
    let marker_file = beside(
        &a.out,
        setup
            .placer
            .as_ref()
            .and_then(|p| p.output_marker_file.as_deref()),
        "_markers.xml",
    );
    rea_core::io::write_atomic(&a.out, r.osim.as_bytes())?;
    rea_core::io::write_atomic(
        &scale_file,
        scale_set_xml(&setup.name, &r.factors).as_bytes(),
    )?;
    marker_set::write(&marker_file, &r.markers)?;
    let mut motion_file = None;
    if let Some(q) = &r.static_q {
        let f = beside(
            &a.out,
            setup
                .placer
                .as_ref()
                .and_then(|p| p.output_motion_file.as_deref()),
            "_static.mot",
        );
        let labels = r
            .model
            .coordinate_names()
            .iter()
            .map(|n| n.to_string())
            .collect();
        let t0 = setup
            .placer
            .as_ref()
            .and_then(|p| p.time_range)
            .map_or(0.0, |t| t[0]);
        Table::new("static pose", labels, vec![t0], q.clone(), false)?.write(&f)?;
        motion_file = Some(f);
    }
    if !a.quiet {
        for m in &r.measurements {
            match m.factor {
                Some(f) => println!("measurement '{}': factor {f:.6}", m.name),
                None => println!("measurement '{}': not used", m.name),
            }
        }
        if let Some((rms, max)) = r.static_errors {
            println!(
                "static pose: marker error RMS {:.2} mm, max {:.2} mm; {} markers placed",
                rms * 1e3,
                max * 1e3,
                r.moved.len()
            );
        }
        println!(
            "wrote {} (total mass {:.3} kg), {}, {}",
            a.out.display(),
            r.model.total_mass(),
            scale_file.display(),
            marker_file.display()
        );
        if let Some(f) = &motion_file {
            println!("wrote the static pose {}", f.display());
        }
    }
    for w in &r.warnings {
        eprintln!("rea: warning: {w}");
    }
    Ok(())
}
