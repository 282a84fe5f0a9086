//! OpenSim IKTaskSet XML (marker and coordinate weights for inverse kinematics), standalone
//! or inside a tool set-up (`InverseKinematicsTool`, or a ScaleTool's `MarkerPlacer`), and
//! the set-up's file and time fields.
//!
//! ```xml
//! <InverseKinematicsTool name="subject01">
//!   <model_file>subject01_simbody.osim</model_file>
//!   <IKTaskSet name="gait2354_IK">
//!     <objects>
//!       <IKMarkerTask name="Sternum"><apply>true</apply><weight>1</weight></IKMarkerTask>
//!       <IKCoordinateTask name="subtalar_angle_r">
//!         <apply>true</apply><weight>1000</weight>
//!         <value_type>default_value</value_type><value>0</value>
//!       </IKCoordinateTask>
//!     </objects>
//!   </IKTaskSet>
//!   <marker_file>subject01_walk1.trc</marker_file>
//!   <coordinate_file></coordinate_file>
//!   <time_range> 0.4 1.6</time_range>
//! </InverseKinematicsTool>
//! ```

use std::collections::HashMap;
use std::path::Path;

use roxmltree::Node;

use super::xml::{
    child, child_bool, child_name, child_number, child_numbers, child_path, child_text,
    element_path, find_element, objects, parse_document, required_name,
};
use crate::error::{Error, Result};

/// Weight of one experimental marker in the IK cost.
#[derive(Debug, Clone, PartialEq)]
pub struct IkMarkerTask {
    /// Marker name.
    pub name: String,
    /// `<apply>`: whether the marker is used (default `true`).
    pub apply: bool,
    /// `<weight>`, finite and non-negative (default 1).
    pub weight: f64,
}

/// Where the target value of a coordinate task comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordinateValueType {
    /// `default_value`: the coordinate's default value in the model.
    DefaultValue,
    /// `manual_value`: [`IkCoordinateTask::value`].
    ManualValue,
    /// `from_file`: the set-up's `coordinate_file`.
    FromFile,
}

impl CoordinateValueType {
    /// The OpenSim spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::DefaultValue => "default_value",
            Self::ManualValue => "manual_value",
            Self::FromFile => "from_file",
        }
    }
}

/// Weight and target of one coordinate in the IK cost.
#[derive(Debug, Clone, PartialEq)]
pub struct IkCoordinateTask {
    /// Coordinate name.
    pub name: String,
    /// `<apply>` (default `true`).
    pub apply: bool,
    /// `<weight>`, finite and non-negative (default 1).
    pub weight: f64,
    /// `<value_type>` (default `default_value`).
    pub value_type: CoordinateValueType,
    /// `<value>` for `manual_value`, in the coordinate's internal units as OpenSim uses it
    /// (radians or metres; default 0).
    pub value: f64,
}

/// An IKTaskSet: marker tasks and coordinate tasks, each in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IkTaskSet {
    /// The `name` attribute (may be empty).
    pub name: String,
    /// The `<IKMarkerTask>` entries (names unique).
    pub marker_tasks: Vec<IkMarkerTask>,
    /// The `<IKCoordinateTask>` entries (names unique).
    pub coordinate_tasks: Vec<IkCoordinateTask>,
}

impl IkTaskSet {
    /// Reads the first `<IKTaskSet>` of a file (a task set file or a tool set-up).
    pub fn read(path: &Path) -> Result<Self> {
        super::read_parsed(path, Self::from_str)
    }

    /// Parses the first `<IKTaskSet>` element anywhere in `text`; `path` is for messages.
    pub fn from_str(text: &str, path: &Path) -> Result<Self> {
        let doc = parse_document(text, path)?;
        let node = find_element(&doc, "IKTaskSet").ok_or_else(|| {
            Error::xml(
                path,
                element_path(&doc.root_element()),
                "no <IKTaskSet> element in the document",
            )
        })?;
        Self::from_node(&node, path)
    }

    /// Reads an `<IKTaskSet>` element. Errors ([`Error::Xml`] with the element path): a task
    /// without a name, duplicate names within marker or within coordinate tasks, a weight
    /// that is not a finite non-negative number, an unknown `value_type`, a bad boolean.
    pub fn from_node(node: &Node, path: &Path) -> Result<Self> {
        let mut set = IkTaskSet {
            name: node.attribute("name").unwrap_or("").to_string(),
            ..Default::default()
        };
        let mut seen_m = HashMap::new();
        for t in objects(node, "IKMarkerTask") {
            let name = unique_name(&t, &mut seen_m, path)?;
            set.marker_tasks.push(IkMarkerTask {
                name,
                apply: child_bool(&t, "apply", true, path)?,
                weight: weight(&t, path)?,
            });
        }
        let mut seen_c = HashMap::new();
        for t in objects(node, "IKCoordinateTask") {
            let name = unique_name(&t, &mut seen_c, path)?;
            let value_type = match child_text(&t, "value_type").as_deref() {
                None | Some("") | Some("default_value") => CoordinateValueType::DefaultValue,
                Some("manual_value") => CoordinateValueType::ManualValue,
                Some("from_file") => CoordinateValueType::FromFile,
                Some(other) => {
                    return Err(Error::xml(
                        path,
                        child_path(&t, "value_type"),
                        format!(
                            "expected default_value, manual_value or from_file, got '{}'",
                            super::text::snippet(other)
                        ),
                    ));
                }
            };
            set.coordinate_tasks.push(IkCoordinateTask {
                name,
                apply: child_bool(&t, "apply", true, path)?,
                weight: weight(&t, path)?,
                value_type,
                value: child_number(&t, "value", path)?.unwrap_or(0.0),
            });
        }
        Ok(set)
    }

    /// One applied marker task per model marker with the marker's weight (the weights a
    /// MarkerSet file cannot carry: write this beside an exported model so that IK and REA
    /// weigh the markers as they did on the source model).
    pub fn from_marker_weights<'a>(
        name: &str,
        markers: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Self {
        IkTaskSet {
            name: name.to_string(),
            marker_tasks: markers
                .into_iter()
                .map(|(n, w)| IkMarkerTask {
                    name: n.to_string(),
                    apply: w > 0.0,
                    weight: w,
                })
                .collect(),
            coordinate_tasks: Vec::new(),
        }
    }

    /// The task set as an OpenSim 4 document (`<OpenSimDocument Version="40000">` holding
    /// the `<IKTaskSet>`), readable by OpenSim's `IKTaskSet` and by [`IkTaskSet::read`].
    pub fn to_xml_string(&self) -> String {
        let esc = |t: &str| {
            t.replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
                .replace('"', "&quot;")
        };
        let num = super::text::format_number;
        let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n");
        s.push_str("<OpenSimDocument Version=\"40000\">\n");
        s.push_str(&format!(
            "\t<IKTaskSet name=\"{}\">\n\t\t<objects>\n",
            esc(&self.name)
        ));
        for t in &self.marker_tasks {
            s.push_str(&format!(
                "\t\t\t<IKMarkerTask name=\"{}\">\n\t\t\t\t<apply>{}</apply>\n\t\t\t\t<weight>{}</weight>\n\t\t\t</IKMarkerTask>\n",
                esc(&t.name),
                t.apply,
                num(t.weight)
            ));
        }
        for t in &self.coordinate_tasks {
            s.push_str(&format!(
                "\t\t\t<IKCoordinateTask name=\"{}\">\n\t\t\t\t<apply>{}</apply>\n\t\t\t\t<weight>{}</weight>\n\t\t\t\t<value_type>{}</value_type>\n\t\t\t\t<value>{}</value>\n\t\t\t</IKCoordinateTask>\n",
                esc(&t.name),
                t.apply,
                num(t.weight),
                t.value_type.as_str(),
                num(t.value)
            ));
        }
        s.push_str("\t\t</objects>\n\t\t<groups />\n\t</IKTaskSet>\n</OpenSimDocument>\n");
        s
    }

    /// Writes [`Self::to_xml_string`] atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        super::write_atomic(path, self.to_xml_string().as_bytes())
    }

    /// The marker task called `name`, if any.
    pub fn marker_task(&self, name: &str) -> Option<&IkMarkerTask> {
        self.marker_tasks.iter().find(|t| t.name == name)
    }

    /// The coordinate task called `name`, if any.
    pub fn coordinate_task(&self, name: &str) -> Option<&IkCoordinateTask> {
        self.coordinate_tasks.iter().find(|t| t.name == name)
    }
}

fn unique_name(t: &Node, seen: &mut HashMap<String, ()>, path: &Path) -> Result<String> {
    let name = required_name(t, path)?;
    if seen.insert(name.clone(), ()).is_some() {
        return Err(Error::xml(
            path,
            element_path(t),
            format!("duplicate {} name '{name}'", t.tag_name().name()),
        ));
    }
    Ok(name)
}

fn weight(t: &Node, path: &Path) -> Result<f64> {
    match child_number(t, "weight", path)? {
        None => Ok(1.0),
        Some(w) if w >= 0.0 => Ok(w),
        Some(w) => Err(Error::xml(
            path,
            child_path(t, "weight"),
            format!("expected a non-negative weight, got {w}"),
        )),
    }
}

/// The IK-related fields of a tool set-up.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSetup {
    /// The element holding the task set (`InverseKinematicsTool`, `MarkerPlacer`, ...).
    pub tool: String,
    /// Its `name` attribute (may be empty).
    pub name: String,
    /// The task set (empty when it lives in [`IkSetup::tasks_file`] and was not loaded).
    pub tasks: IkTaskSet,
    /// `<IKTaskSet file="...">`: the task set lives in another file (relative to the set-up).
    pub tasks_file: Option<String>,
    /// `<model_file>` (`None` when absent, empty or `Unassigned`; likewise below).
    pub model_file: Option<String>,
    /// `<marker_file>`: the TRC trial.
    pub marker_file: Option<String>,
    /// `<coordinate_file>`: coordinates for `from_file` tasks.
    pub coordinate_file: Option<String>,
    /// `<output_motion_file>`.
    pub output_motion_file: Option<String>,
    /// `<time_range>`: first and last time, s.
    pub time_range: Option<[f64; 2]>,
}

impl IkSetup {
    /// Reads a set-up file; a task set given as `<IKTaskSet file="...">` is loaded from that
    /// file, relative to the set-up's folder.
    pub fn read(path: &Path) -> Result<Self> {
        let text = super::read_text(path)?;
        let mut setup = Self::from_str(&text, path)?;
        if let Some(f) = &setup.tasks_file {
            let p = path.parent().unwrap_or(Path::new("")).join(f);
            setup.tasks = IkTaskSet::read(&p)?;
        }
        Ok(setup)
    }

    /// Parses a set-up: the `InverseKinematicsTool` element if there is one, else the parent
    /// of the first `<IKTaskSet>` (e.g. a ScaleTool's `MarkerPlacer`). The fields are that
    /// element's children. `path` is for messages; an external tasks file is not loaded.
    pub fn from_str(text: &str, path: &Path) -> Result<Self> {
        let doc = parse_document(text, path)?;
        let tool = find_element(&doc, "InverseKinematicsTool")
            .or_else(|| find_element(&doc, "IKTaskSet").and_then(|t| t.parent_element()))
            .ok_or_else(|| {
                Error::xml(
                    path,
                    element_path(&doc.root_element()),
                    "no <InverseKinematicsTool> or <IKTaskSet> element in the document",
                )
            })?;
        let task_node = child(&tool, "IKTaskSet");
        let tasks_file = task_node
            .and_then(|t| t.attribute("file"))
            .map(str::trim)
            .filter(|f| !f.is_empty())
            .map(str::to_string);
        let tasks = match task_node {
            Some(t) => IkTaskSet::from_node(&t, path)?,
            None => IkTaskSet::default(),
        };
        let time_range = match child_numbers(&tool, "time_range", path)? {
            None => None,
            Some(v) => match v.as_slice() {
                [a, b] if a.is_finite() && b.is_finite() && a <= b => Some([*a, *b]),
                _ => {
                    return Err(Error::xml(
                        path,
                        child_path(&tool, "time_range"),
                        format!("expected two finite times, first <= last (s), got {v:?}"),
                    ));
                }
            },
        };
        Ok(IkSetup {
            tool: tool.tag_name().name().to_string(),
            name: tool.attribute("name").unwrap_or("").to_string(),
            tasks,
            tasks_file,
            model_file: child_name(&tool, "model_file"),
            marker_file: child_name(&tool, "marker_file"),
            coordinate_file: child_name(&tool, "coordinate_file"),
            output_motion_file: child_name(&tool, "output_motion_file"),
            time_range,
        })
    }
}

#[cfg(test)]
mod tests;
