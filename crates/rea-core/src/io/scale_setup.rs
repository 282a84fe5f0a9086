//! OpenSim ScaleTool set-up files (`Setup_Scale.xml`): the `GenericModelMaker`, the
//! `ModelScaler` (scaling order, `MeasurementSet` with marker pairs and body axes, `ScaleSet`
//! manual factors, marker file, time range, mass distribution, output files) and the
//! `MarkerPlacer` (its `IKTaskSet`, marker file, time range, maximum marker movement, output
//! files).
//!
//! File names are kept as written; [`ScaleSetup::resolve`] joins them to the set-up's folder,
//! as OpenSim's ScaleTool does (it runs with the set-up's folder as the subject's path).
//! Errors name the file and the element path and say what was expected ([`Error::Xml`]).
//! The semantics (what the scaler does with these values) are in [`crate::scale`].

use std::path::{Path, PathBuf};

use roxmltree::Node;

use super::ik_tasks::IkTaskSet;
use super::xml::{
    child, child_bool, child_name, child_number, child_numbers, child_path, child_text,
    element_path, find_element, objects, parse_document,
};
use crate::error::{Error, Result};

/// One step of `<scaling_order>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScalingStep {
    /// `measurements`: factors from marker-pair distances.
    Measurements,
    /// `manualScale`: the `ScaleSet`'s factors.
    ManualScale,
}

/// A body scaled by a measurement, on the axes flagged.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyScale {
    /// Body name (`<BodyScale name=...>`).
    pub body: String,
    /// `<axes>`: X, Y, Z flags.
    pub axes: [bool; 3],
}

/// A `<Measurement>`: the mean ratio of experimental to model marker-pair distances, applied
/// to the listed body axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    pub name: String,
    /// `<apply>` (default true).
    pub apply: bool,
    /// `<MarkerPairSet>`: the two marker names of each pair.
    pub pairs: Vec<[String; 2]>,
    /// `<BodyScaleSet>`.
    pub bodies: Vec<BodyScale>,
}

/// A `<Scale>` of the manual `ScaleSet` (or of a written scale factors file).
#[derive(Debug, Clone, PartialEq)]
pub struct ManualScale {
    /// `<segment>`: body name.
    pub segment: String,
    /// `<scales>`: X, Y, Z factors.
    pub scales: [f64; 3],
    /// `<apply>` (default true).
    pub apply: bool,
}

/// The `<ModelScaler>` element.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelScalerSetup {
    /// `<apply>` (default true).
    pub apply: bool,
    /// `<scaling_order>` (default `measurements`).
    pub scaling_order: Vec<ScalingStep>,
    pub measurements: Vec<Measurement>,
    pub manual_scales: Vec<ManualScale>,
    /// `<marker_file>` (`None`: absent, empty or `Unassigned`).
    pub marker_file: Option<String>,
    /// `<time_range>`, s.
    pub time_range: Option<[f64; 2]>,
    /// `<preserve_mass_distribution>` (default false).
    pub preserve_mass_distribution: bool,
    /// `<output_model_file>` (the scaled model before marker placement).
    pub output_model_file: Option<String>,
    /// `<output_scale_file>` (the scale factors applied).
    pub output_scale_file: Option<String>,
}

/// The `<MarkerPlacer>` element.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerPlacerSetup {
    /// `<apply>` (default true).
    pub apply: bool,
    /// `<IKTaskSet>`: marker weights and coordinate tasks of the static IK.
    pub tasks: IkTaskSet,
    pub marker_file: Option<String>,
    /// `<coordinate_file>` (coordinates for `from_file` tasks; not supported by rea).
    pub coordinate_file: Option<String>,
    /// `<time_range>`, s.
    pub time_range: Option<[f64; 2]>,
    /// `<max_marker_movement>`, m (negative: no limit; only a warning in OpenSim).
    pub max_marker_movement: f64,
    /// `<output_model_file>`: the scaled model with its markers placed.
    pub output_model_file: Option<String>,
    /// `<output_marker_file>`: the placed marker set.
    pub output_marker_file: Option<String>,
    /// `<output_motion_file>`: the static pose.
    pub output_motion_file: Option<String>,
}

/// A ScaleTool set-up. See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleSetup {
    /// The file it was read from (for messages).
    pub path: PathBuf,
    /// `<ScaleTool name=...>`: the subject's name.
    pub name: String,
    /// `<mass>`, kg (`-1`, or absent: keep the model's mass).
    pub mass: f64,
    /// `<GenericModelMaker>/<model_file>`.
    pub model_file: Option<String>,
    /// `<GenericModelMaker>/<marker_set_file>`: markers that replace or add to the model's.
    pub marker_set_file: Option<String>,
    /// `None` when the element is absent (not applied).
    pub scaler: Option<ModelScalerSetup>,
    /// `None` when the element is absent (not applied).
    pub placer: Option<MarkerPlacerSetup>,
}

impl ScaleSetup {
    /// Reads a set-up file.
    pub fn read(path: &Path) -> Result<Self> {
        super::read_parsed(path, Self::from_str)
    }

    /// Parses a set-up; `path` is used in messages and by [`ScaleSetup::resolve`].
    pub fn from_str(text: &str, path: &Path) -> Result<Self> {
        let doc = parse_document(text, path)?;
        let tool = find_element(&doc, "ScaleTool").ok_or_else(|| {
            Error::xml(
                path,
                element_path(&doc.root_element()),
                "no <ScaleTool> element in the document",
            )
        })?;
        let mass = child_number(&tool, "mass", path)?.unwrap_or(-1.0);
        let (model_file, marker_set_file) = match child(&tool, "GenericModelMaker") {
            Some(g) => (
                child_name(&g, "model_file"),
                child_name(&g, "marker_set_file"),
            ),
            None => (None, None),
        };
        let scaler = match child(&tool, "ModelScaler") {
            Some(s) => Some(read_scaler(&s, path)?),
            None => None,
        };
        let placer = match child(&tool, "MarkerPlacer") {
            Some(p) => Some(read_placer(&p, path)?),
            None => None,
        };
        Ok(ScaleSetup {
            path: path.to_path_buf(),
            name: tool.attribute("name").unwrap_or("").to_string(),
            mass,
            model_file,
            marker_set_file,
            scaler,
            placer,
        })
    }

    /// A file named in the set-up, relative to the set-up's folder (absolute names as is).
    pub fn resolve(&self, file: &str) -> PathBuf {
        let p = Path::new(file);
        if p.is_absolute() {
            return p.to_path_buf();
        }
        self.path.parent().unwrap_or(Path::new("")).join(p)
    }
}

fn read_scaler(node: &Node, path: &Path) -> Result<ModelScalerSetup> {
    let scaling_order = match child_text(node, "scaling_order") {
        None => vec![ScalingStep::Measurements],
        Some(t) => t
            .split_whitespace()
            .map(|w| match w {
                "measurements" => Ok(ScalingStep::Measurements),
                "manualScale" => Ok(ScalingStep::ManualScale),
                other => Err(Error::xml(
                    path,
                    child_path(node, "scaling_order"),
                    format!("expected 'measurements' or 'manualScale', got '{other}'"),
                )),
            })
            .collect::<Result<_>>()?,
    };
    let mut measurements = Vec::new();
    if let Some(set) = child(node, "MeasurementSet") {
        for m in objects(&set, "Measurement") {
            measurements.push(read_measurement(&m, path)?);
        }
    }
    let manual_scales = match child(node, "ScaleSet") {
        Some(set) => read_scale_set(&set, path)?,
        None => Vec::new(),
    };
    Ok(ModelScalerSetup {
        apply: child_bool(node, "apply", true, path)?,
        scaling_order,
        measurements,
        manual_scales,
        marker_file: child_name(node, "marker_file"),
        time_range: time_range(node, path)?,
        preserve_mass_distribution: child_bool(node, "preserve_mass_distribution", false, path)?,
        output_model_file: child_name(node, "output_model_file"),
        output_scale_file: child_name(node, "output_scale_file"),
    })
}

fn read_measurement(m: &Node, path: &Path) -> Result<Measurement> {
    let name = m.attribute("name").unwrap_or("").to_string();
    let mut pairs = Vec::new();
    if let Some(set) = child(m, "MarkerPairSet") {
        for p in objects(&set, "MarkerPair") {
            let t = child_text(&p, "markers").unwrap_or_default();
            let w: Vec<&str> = t.split_whitespace().collect();
            match w.as_slice() {
                [a, b] => pairs.push([a.to_string(), b.to_string()]),
                _ => {
                    return Err(Error::xml(
                        path,
                        child_path(&p, "markers"),
                        format!("expected two marker names, got {} words '{t}'", w.len()),
                    ));
                }
            }
        }
    }
    let mut bodies = Vec::new();
    if let Some(set) = child(m, "BodyScaleSet") {
        for b in objects(&set, "BodyScale") {
            let body = match b.attribute("name").map(str::trim) {
                Some(n) if !n.is_empty() => n.to_string(),
                _ => {
                    return Err(Error::xml(
                        path,
                        element_path(&b),
                        "missing or empty name attribute (the body to scale)",
                    ));
                }
            };
            let mut axes = [false; 3];
            for w in child_text(&b, "axes")
                .unwrap_or_default()
                .split_whitespace()
            {
                match w.to_ascii_uppercase().as_str() {
                    "X" => axes[0] = true,
                    "Y" => axes[1] = true,
                    "Z" => axes[2] = true,
                    _ => {
                        return Err(Error::xml(
                            path,
                            child_path(&b, "axes"),
                            format!("expected axis names X, Y or Z, got '{w}'"),
                        ));
                    }
                }
            }
            bodies.push(BodyScale { body, axes });
        }
    }
    Ok(Measurement {
        name,
        apply: child_bool(m, "apply", true, path)?,
        pairs,
        bodies,
    })
}

/// The `<Scale>` entries of a `<ScaleSet>` element.
pub fn read_scale_set(set: &Node, path: &Path) -> Result<Vec<ManualScale>> {
    let mut out = Vec::new();
    for s in objects(set, "Scale") {
        let segment = child_name(&s, "segment").ok_or_else(|| {
            Error::xml(
                path,
                child_path(&s, "segment"),
                "missing or empty: expected the name of the body to scale",
            )
        })?;
        let scales = match child_numbers(&s, "scales", path)? {
            Some(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => [v[0], v[1], v[2]],
            other => {
                return Err(Error::xml(
                    path,
                    child_path(&s, "scales"),
                    format!("expected 3 finite scale factors (X Y Z), got {other:?}"),
                ));
            }
        };
        out.push(ManualScale {
            segment,
            scales,
            apply: child_bool(&s, "apply", true, path)?,
        });
    }
    Ok(out)
}

fn read_placer(node: &Node, path: &Path) -> Result<MarkerPlacerSetup> {
    let tasks = match child(node, "IKTaskSet") {
        Some(t) => {
            if let Some(f) = t.attribute("file").map(str::trim).filter(|f| !f.is_empty()) {
                let p = path.parent().unwrap_or(Path::new("")).join(f);
                IkTaskSet::read(&p)?
            } else {
                IkTaskSet::from_node(&t, path)?
            }
        }
        None => IkTaskSet::default(),
    };
    Ok(MarkerPlacerSetup {
        apply: child_bool(node, "apply", true, path)?,
        tasks,
        marker_file: child_name(node, "marker_file"),
        coordinate_file: child_name(node, "coordinate_file"),
        time_range: time_range(node, path)?,
        max_marker_movement: child_number(node, "max_marker_movement", path)?.unwrap_or(-1.0),
        output_model_file: child_name(node, "output_model_file"),
        output_marker_file: child_name(node, "output_marker_file"),
        output_motion_file: child_name(node, "output_motion_file"),
    })
}

fn time_range(node: &Node, path: &Path) -> Result<Option<[f64; 2]>> {
    match child_numbers(node, "time_range", path)? {
        None => Ok(None),
        Some(v) => match v.as_slice() {
            [a, b] if a.is_finite() && b.is_finite() && a <= b => Ok(Some([*a, *b])),
            _ => Err(Error::xml(
                path,
                child_path(node, "time_range"),
                format!("expected two finite times, first <= last (s), got {v:?}"),
            )),
        },
    }
}

/// The scale factors as an OpenSim `ScaleSet` document (what OpenSim writes as
/// `output_scale_file`), one `<Scale>` per body in the order given.
pub fn scale_set_xml(name: &str, scales: &[(String, [f64; 3])]) -> String {
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n");
    s.push_str("<OpenSimDocument Version=\"40000\">\n");
    s.push_str(&format!(
        "\t<ScaleSet name=\"{}\">\n\t\t<objects>\n",
        super::xml::escape(name)
    ));
    for (body, [x, y, z]) in scales {
        s.push_str(&format!(
            "\t\t\t<Scale>\n\t\t\t\t<scales> {x:?} {y:?} {z:?}</scales>\n\t\t\t\t<segment>{}</segment>\n\t\t\t\t<apply>true</apply>\n\t\t\t</Scale>\n",
            super::xml::escape(body)
        ));
    }
    s.push_str("\t\t</objects>\n\t\t<groups />\n\t</ScaleSet>\n</OpenSimDocument>\n");
    s
}

/// Reads a `ScaleSet` file (e.g. one written by [`scale_set_xml`] or by OpenSim).
pub fn read_scale_set_file(path: &Path) -> Result<Vec<ManualScale>> {
    let t = super::read_text(path)?;
    let doc = parse_document(&t, path)?;
    let set = find_element(&doc, "ScaleSet").ok_or_else(|| {
        Error::xml(
            path,
            element_path(&doc.root_element()),
            "no <ScaleSet> element in the document",
        )
    })?;
    read_scale_set(&set, path)
}
