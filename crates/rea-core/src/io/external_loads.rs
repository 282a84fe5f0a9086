//! OpenSim ExternalLoads XML (the `.xml` that pairs with a GRF `.mot`), and its combination
//! with the GRF table into per-contact time series.
//!
//! ```xml
//! <OpenSimDocument Version="20302">
//!   <ExternalLoads name="Ex2">
//!     <objects>
//!       <ExternalForce name="right">
//!         <isDisabled>false</isDisabled>          (OpenSim 3; OpenSim 4: <appliesForce>)
//!         <applied_to_body>calcn_r</applied_to_body>
//!         <force_expressed_in_body>ground</force_expressed_in_body>
//!         <point_expressed_in_body>ground</point_expressed_in_body>
//!         <force_identifier>ground_force_v</force_identifier>  -> columns ground_force_vx/y/z
//!         <point_identifier>ground_force_p</point_identifier>
//!         <torque_identifier>ground_torque_</torque_identifier>
//!         <data_source_name>Unassigned</data_source_name>
//!       </ExternalForce> ...
//!     </objects>
//!     <datafile>subject01_walk1_grf.mot</datafile>
//!   </ExternalLoads>
//! </OpenSimDocument>
//! ```

use std::collections::HashMap;
use std::path::Path;

use roxmltree::Node;

use super::storage::Table;
use super::xml::{
    child, child_bool, child_name, child_number, child_path, element_path, escape, find_element,
    objects, parse_document, required_name,
};
use crate::contact::GroundReaction;
use crate::error::{Error, Result};

/// One `<ExternalForce>`: which table columns hold a force, its point of application and a
/// free torque, and on which body it acts.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalForce {
    /// The `name` attribute (unique within the file).
    pub name: String,
    /// Whether the force is applied: OpenSim 4 `<appliesForce>`, or not OpenSim 3
    /// `<isDisabled>`; `true` when neither is present.
    pub applies_force: bool,
    /// Body the force acts on (e.g. `calcn_r`).
    pub applied_to_body: String,
    /// Frame of the force and torque columns (`ground` when absent).
    pub force_expressed_in_body: String,
    /// Frame of the point columns (`ground` when absent).
    pub point_expressed_in_body: String,
    /// Column prefix of the force, N: the table has `{id}x`, `{id}y`, `{id}z`.
    pub force_identifier: Option<String>,
    /// Column prefix of the point of application, m.
    pub point_identifier: Option<String>,
    /// Column prefix of the free torque, N m.
    pub torque_identifier: Option<String>,
    /// `<data_source_name>` (`None` for empty or `Unassigned`).
    pub data_source_name: Option<String>,
}

/// The contents of an ExternalLoads file.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalLoads {
    /// The `name` attribute of `<ExternalLoads>` (may be empty).
    pub name: String,
    /// The external forces in file order.
    pub forces: Vec<ExternalForce>,
    /// `<datafile>`: the GRF Storage file, relative to the XML's folder as OpenSim resolves it.
    pub datafile: Option<String>,
    /// `<external_loads_model_kinematics_file>` (OpenSim 3 only).
    pub external_loads_model_kinematics_file: Option<String>,
    /// `<lowpass_cutoff_frequency_for_load_kinematics>`, Hz (negative: no filtering).
    pub lowpass_cutoff_frequency_for_load_kinematics: Option<f64>,
}

impl ExternalLoads {
    /// Reads an ExternalLoads XML file.
    pub fn read(path: &Path) -> Result<Self> {
        super::read_parsed(path, Self::from_str)
    }

    /// Parses ExternalLoads XML: the first `<ExternalLoads>` element anywhere in the document
    /// (so a tool set-up embedding one works too). `path` is used in error messages only.
    pub fn from_str(text: &str, path: &Path) -> Result<Self> {
        let doc = parse_document(text, path)?;
        let node = find_element(&doc, "ExternalLoads").ok_or_else(|| {
            Error::xml(
                path,
                element_path(&doc.root_element()),
                "no <ExternalLoads> element in the document",
            )
        })?;
        Self::from_node(&node, path)
    }

    /// Reads an `<ExternalLoads>` element. Errors ([`Error::Xml`] with the element path): an
    /// ExternalForce without a name or `applied_to_body`, duplicate ExternalForce names,
    /// booleans or numbers that do not parse.
    pub fn from_node(node: &Node, path: &Path) -> Result<Self> {
        let mut forces: Vec<ExternalForce> = Vec::new();
        let mut seen = HashMap::new();
        for f in objects(node, "ExternalForce") {
            let name = required_name(&f, path)?;
            if seen.insert(name.clone(), ()).is_some() {
                return Err(Error::xml(
                    path,
                    element_path(&f),
                    format!("duplicate ExternalForce name '{name}'"),
                ));
            }
            let applies_force = if child(&f, "appliesForce").is_some() {
                child_bool(&f, "appliesForce", true, path)?
            } else {
                !child_bool(&f, "isDisabled", false, path)?
            };
            let applied_to_body = child_name(&f, "applied_to_body").ok_or_else(|| {
                Error::xml(
                    path,
                    child_path(&f, "applied_to_body"),
                    "missing or empty: the body the force acts on",
                )
            })?;
            forces.push(ExternalForce {
                name,
                applies_force,
                applied_to_body,
                force_expressed_in_body: child_name(&f, "force_expressed_in_body")
                    .unwrap_or_else(|| "ground".into()),
                point_expressed_in_body: child_name(&f, "point_expressed_in_body")
                    .unwrap_or_else(|| "ground".into()),
                force_identifier: child_name(&f, "force_identifier"),
                point_identifier: child_name(&f, "point_identifier"),
                torque_identifier: child_name(&f, "torque_identifier"),
                data_source_name: child_name(&f, "data_source_name"),
            });
        }
        Ok(ExternalLoads {
            name: node.attribute("name").unwrap_or("").to_string(),
            forces,
            datafile: child_name(node, "datafile"),
            external_loads_model_kinematics_file: child_name(
                node,
                "external_loads_model_kinematics_file",
            ),
            lowpass_cutoff_frequency_for_load_kinematics: child_number(
                node,
                "lowpass_cutoff_frequency_for_load_kinematics",
                path,
            )?,
        })
    }

    /// Every ExternalForce has a name and a body, and no name repeats.
    fn check_forces(&self) -> Result<()> {
        let mut seen = HashMap::new();
        for f in &self.forces {
            if f.name.is_empty() || f.applied_to_body.is_empty() {
                return Err(Error::invalid(
                    "ExternalForce",
                    "a name and an applied_to_body",
                    format!("name '{}', body '{}'", f.name, f.applied_to_body),
                ));
            }
            if seen.insert(f.name.as_str(), ()).is_some() {
                return Err(Error::DuplicateName {
                    kind: "ExternalForce",
                    name: f.name.clone(),
                });
            }
        }
        Ok(())
    }

    /// The loads as an OpenSim 4 document (`Version="40000"`). The name attribute,
    /// identifiers, data source and the optional fields are written only when set.
    pub fn to_xml_string(&self) -> Result<String> {
        self.check_forces()?;
        let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n");
        s.push_str("<OpenSimDocument Version=\"40000\">\n");
        if self.name.is_empty() {
            s.push_str("\t<ExternalLoads>\n\t\t<objects>\n");
        } else {
            s.push_str(&format!(
                "\t<ExternalLoads name=\"{}\">\n\t\t<objects>\n",
                escape(&self.name)
            ));
        }
        for f in &self.forces {
            external_force_xml(&mut s, f);
        }
        s.push_str("\t\t</objects>\n\t\t<groups />\n");
        let top = |s: &mut String, tag: &str, v: &str| {
            s.push_str(&format!("\t\t<{tag}>{}</{tag}>\n", escape(v)));
        };
        if let Some(d) = &self.datafile {
            top(&mut s, "datafile", d);
        }
        if let Some(k) = &self.external_loads_model_kinematics_file {
            top(&mut s, "external_loads_model_kinematics_file", k);
        }
        if let Some(fc) = self.lowpass_cutoff_frequency_for_load_kinematics {
            top(
                &mut s,
                "lowpass_cutoff_frequency_for_load_kinematics",
                &super::text::format_number(fc),
            );
        }
        s.push_str("\t</ExternalLoads>\n</OpenSimDocument>\n");
        Ok(s)
    }

    /// Writes the loads (see [`ExternalLoads::to_xml_string`]) atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        super::write_atomic(path, self.to_xml_string()?.as_bytes())
    }
}

/// One `<ExternalForce>` element (inside `<objects>`).
fn external_force_xml(s: &mut String, f: &ExternalForce) {
    let el = |s: &mut String, tag: &str, v: &str| {
        s.push_str(&format!("\t\t\t\t<{tag}>{}</{tag}>\n", escape(v)));
    };
    s.push_str(&format!(
        "\t\t\t<ExternalForce name=\"{}\">\n",
        escape(&f.name)
    ));
    el(
        s,
        "appliesForce",
        if f.applies_force { "true" } else { "false" },
    );
    el(s, "applied_to_body", &f.applied_to_body);
    el(s, "force_expressed_in_body", &f.force_expressed_in_body);
    el(s, "point_expressed_in_body", &f.point_expressed_in_body);
    for (tag, v) in [
        ("force_identifier", &f.force_identifier),
        ("point_identifier", &f.point_identifier),
        ("torque_identifier", &f.torque_identifier),
        ("data_source_name", &f.data_source_name),
    ] {
        if let Some(v) = v {
            el(s, tag, v);
        }
    }
    s.push_str("\t\t\t</ExternalForce>\n");
}

/// All applied external loads of a trial on the time base of the GRF table.
#[derive(Debug, Clone, PartialEq)]
pub struct Contacts {
    /// Time, s (`n_frames`), the GRF table's.
    pub time: Vec<f64>,
    /// One reaction per applied ExternalForce, in file order, on the body it names (its
    /// `name` the ExternalForce's, on `time`, every sample on): force N, point of
    /// application m (zeros without a force or point identifier, where it does not matter),
    /// free torque N m (zeros without a torque identifier), ground frame.
    pub contacts: Vec<GroundReaction<String>>,
}

impl Contacts {
    /// Number of time samples.
    pub fn n_frames(&self) -> usize {
        self.time.len()
    }

    /// The contact called `name`.
    pub fn contact(&self, name: &str) -> Result<&GroundReaction<String>> {
        self.contacts
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| {
                Error::unknown(
                    "contact",
                    name,
                    self.contacts.iter().map(|c| c.name.as_str()),
                )
            })
    }
}

/// Combines the ExternalForce entries with their GRF table into ground-frame time series.
///
/// For each applied ExternalForce the columns `{identifier}x`, `{identifier}y`,
/// `{identifier}z` are taken for force (N), point (m) and torque (N m), as OpenSim does;
/// disabled forces are skipped. Values are used as they are (no unit conversion: OpenSim's
/// convention is N, m, N m).
///
/// Errors: a force or torque not expressed in `ground`, or a point not expressed in
/// `ground`, or a force without a point identifier (point at the body origin) →
/// [`Error::Unsupported`] naming the ExternalForce; a missing column →
/// [`Error::UnknownName`] naming the column and the ExternalForce.
pub fn contacts_from_table(loads: &ExternalLoads, table: &Table) -> Result<Contacts> {
    let n = table.n_rows();
    let mut contacts = Vec::new();
    for f in loads.forces.iter().filter(|f| f.applies_force) {
        let not_ground = |what: &str, frame: &str| Error::Unsupported {
            what: format!(
                "ExternalForce '{}': {what} expressed in '{frame}' (only 'ground' is supported)",
                f.name
            ),
        };
        if (f.force_identifier.is_some() || f.torque_identifier.is_some())
            && f.force_expressed_in_body != "ground"
        {
            return Err(not_ground("force/torque", &f.force_expressed_in_body));
        }
        if f.point_identifier.is_some() && f.point_expressed_in_body != "ground" {
            return Err(not_ground("point", &f.point_expressed_in_body));
        }
        if f.force_identifier.is_some() && f.point_identifier.is_none() {
            return Err(Error::Unsupported {
                what: format!(
                    "ExternalForce '{}': no point_identifier (force applied at the origin of \
                     '{}' needs body kinematics)",
                    f.name, f.applied_to_body
                ),
            });
        }
        let series = |role: &str, id: &Option<String>| -> Result<Vec<[f64; 3]>> {
            let Some(id) = id else {
                return Ok(vec![[0.0; 3]; n]);
            };
            let mut cols = Vec::with_capacity(3);
            for axis in ["x", "y", "z"] {
                let col = format!("{id}{axis}");
                let j = table.column_index(&col).map_err(|_| Error::UnknownName {
                    kind: "column",
                    name: col.clone(),
                    hint: format!(
                        "needed by ExternalForce '{}' ({role}_identifier '{id}'); the table has {}",
                        f.name,
                        preview(&table.labels)
                    ),
                })?;
                cols.push(table.column_at(j));
            }
            Ok((0..n)
                .map(|i| std::array::from_fn(|a| cols[a].get(i).copied().unwrap_or(f64::NAN)))
                .collect())
        };
        contacts.push(GroundReaction::from_samples(
            f.name.clone(),
            f.applied_to_body.clone(),
            table.time.clone(),
            series("force", &f.force_identifier)?,
            series("point", &f.point_identifier)?,
            series("torque", &f.torque_identifier)?,
        ));
    }
    Ok(Contacts {
        time: table.time.clone(),
        contacts,
    })
}

/// The force plates of a GRF table read without an ExternalLoads file, for the automatic
/// assignment to the feet: every column prefix `P` with `Pground_force_vx/vy/vz` and
/// `Pground_force_px/py/pz` is one plate named `Pground_force` (OpenSim's GRF naming, as
/// in `subject01_walk1_grf.mot` and as `rea convert` writes: `1_ground_force_vx`, ...);
/// `Pground_torque_x/y/z` is its free moment (zero when absent). Points of unloaded
/// samples do not matter (the vertical force decides). No such column is an error.
pub fn plates_from_table(table: &Table, path: &Path) -> Result<Vec<GroundReaction<()>>> {
    let mut plates = Vec::new();
    for label in &table.labels {
        let Some(prefix) = label.strip_suffix("ground_force_vx") else {
            continue;
        };
        let col = |name: String| -> Result<Vec<f64>> {
            table.column(&name).map_err(|_| {
                Error::invalid(
                    format!("{}: force plate '{prefix}ground_force'", path.display()),
                    format!("a column '{name}'"),
                    "none",
                )
            })
        };
        let tri = |stem: &str, required: bool| -> Result<Vec<[f64; 3]>> {
            let mut v = Vec::new();
            for ax in ["x", "y", "z"] {
                let name = format!("{prefix}{stem}{ax}");
                v.push(if required || table.column_index(&name).is_ok() {
                    col(name)?
                } else {
                    vec![0.0; table.n_rows()]
                });
            }
            Ok((0..table.n_rows())
                .map(|k| [v[0][k], v[1][k], v[2][k]])
                .collect())
        };
        plates.push(GroundReaction::from_samples(
            format!("{prefix}ground_force"),
            (),
            table.time.clone(),
            tri("ground_force_v", true)?,
            tri("ground_force_p", true)?,
            tri("ground_torque_", false)?,
        ));
    }
    if plates.is_empty() {
        return Err(Error::invalid(
            format!("{}: columns", path.display()),
            "force plate columns named as OpenSim's GRF files (ground_force_vx, 1_ground_force_vx, ...), or an ExternalLoads file naming the columns",
            table
                .labels
                .iter()
                .take(6)
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
        ));
    }
    Ok(plates)
}

fn preview(labels: &[String]) -> String {
    let shown: Vec<&str> = labels.iter().take(8).map(String::as_str).collect();
    if labels.len() > shown.len() {
        format!("{}, ... ({} columns)", shown.join(", "), labels.len())
    } else {
        shown.join(", ")
    }
}

#[cfg(test)]
mod tests;
