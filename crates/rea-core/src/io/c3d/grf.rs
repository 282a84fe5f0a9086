//! Force-plate outputs as OpenSim ground reactions: a GRF Storage table and the
//! ExternalLoads that reference its columns.

use super::force_plate::PlateOutput;
use crate::error::{Error, Result};
use crate::io::external_loads::{ExternalForce, ExternalLoads};
use crate::io::storage::Table;

/// The column prefix of plate `k` (1-based): `{k}_`, so plate 1 has `1_ground_force_vx`.
fn prefix(k: usize) -> String {
    format!("{k}_")
}

/// The plate outputs as an OpenSim GRF table (time = the analog time): for plate `k`
/// (1-based) the columns `{k}_ground_force_vx/vy/vz` (N), `{k}_ground_force_px/py/pz` (m),
/// then after all plates `{k}_ground_torque_x/y/z` (N m, the free moment), in the lab axes
/// of the C3D file (no rotation to OpenSim's y-up).
///
/// Samples where the plate is unloaded (COP NaN, see
/// [`ForcePlateSettings::cop_min_force`](super::ForcePlateSettings::cop_min_force)) are
/// written as zero force, point and torque, as OpenSim's example GRF files have them: a
/// force below the threshold is plate noise, and OpenSim needs numbers.
///
/// Column order follows OpenSim's `subject01_walk1_grf.mot` (forces and points of every
/// plate, then the torques). The naming differs from that file, whose two plates are
/// unprefixed (right foot) and `1_` (left foot): numbering every plate keeps the columns
/// tied to the plate, not to a foot that the C3D does not name.
///
/// Errors: no plates, or plates of different lengths.
pub fn grf_table(outputs: &[PlateOutput]) -> Result<Table> {
    let Some(first) = outputs.first() else {
        return Err(Error::invalid(
            "force plates",
            "at least one plate for a GRF table",
            "none in the file",
        ));
    };
    let n = first.n_samples();
    if let Some(o) = outputs.iter().find(|o| o.n_samples() != n) {
        return Err(Error::shape(
            format!("force plate {} samples", o.plate),
            n,
            o.n_samples(),
        ));
    }
    let mut labels = Vec::new();
    for o in outputs {
        let p = prefix(o.plate);
        for axis in ["x", "y", "z"] {
            labels.push(format!("{p}ground_force_v{axis}"));
        }
        for axis in ["x", "y", "z"] {
            labels.push(format!("{p}ground_force_p{axis}"));
        }
    }
    for o in outputs {
        for axis in ["x", "y", "z"] {
            labels.push(format!("{}ground_torque_{axis}", prefix(o.plate)));
        }
    }
    let n_cols = labels.len();
    let mut data = Vec::with_capacity(n * n_cols);
    let get3 = |v: &[f64], i: usize| -> [f64; 3] {
        match v.get(3 * i..3 * i + 3) {
            Some([x, y, z]) => [*x, *y, *z],
            _ => [f64::NAN; 3],
        }
    };
    for i in 0..n {
        let loaded = |o: &PlateOutput| get3(&o.cop, i).iter().all(|v| v.is_finite());
        for o in outputs {
            if loaded(o) {
                data.extend_from_slice(&get3(&o.force, i));
                data.extend_from_slice(&get3(&o.cop, i));
            } else {
                data.extend_from_slice(&[0.0; 6]);
            }
        }
        for o in outputs {
            if loaded(o) {
                data.extend_from_slice(&get3(&o.free_moment, i));
            } else {
                data.extend_from_slice(&[0.0; 3]);
            }
        }
    }
    Table::new("GRF", labels, first.time.clone(), data, false)
}

/// ExternalLoads for the columns of [`grf_table`]: one `ExternalForce` per plate named
/// `plate{k}`, force, point and torque expressed in `ground`, applied to `bodies[k-1]` when
/// given and otherwise to the placeholder body `plate{k}` (OpenSim then stops with an unknown
/// body until the user names the foot: a wrong guess would silently load the wrong leg).
/// `datafile` is written as `<datafile>` (the GRF file, relative to the XML's folder).
pub fn grf_external_loads(
    outputs: &[PlateOutput],
    bodies: &[Option<String>],
    datafile: Option<&str>,
) -> ExternalLoads {
    let forces = outputs
        .iter()
        .map(|o| {
            let p = prefix(o.plate);
            let name = format!("plate{}", o.plate);
            let body = bodies
                .get(o.plate.saturating_sub(1))
                .and_then(|b| b.clone())
                .unwrap_or_else(|| name.clone());
            ExternalForce {
                name,
                applies_force: true,
                applied_to_body: body,
                force_expressed_in_body: "ground".into(),
                point_expressed_in_body: "ground".into(),
                force_identifier: Some(format!("{p}ground_force_v")),
                point_identifier: Some(format!("{p}ground_force_p")),
                torque_identifier: Some(format!("{p}ground_torque_")),
                data_source_name: None,
            }
        })
        .collect();
    ExternalLoads {
        name: "externalloads".into(),
        forces,
        datafile: datafile.map(str::to_string),
        external_loads_model_kinematics_file: None,
        lowpass_cutoff_frequency_for_load_kinematics: None,
    }
}
