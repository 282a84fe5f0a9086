//! `CoordinateCouplerConstraint`s of an `.osim` file, folded into the independent
//! coordinate: the dependent coordinate leaves `q` and the axes it drove follow the
//! independent one through the composed function.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use roxmltree::Node;

use super::super::xml::{
    child, child_bool, child_name, child_number, child_path, child_text, element_path,
    required_name,
};
use super::functions::{function_element, parse_function};
use super::joints::JointDesc;
use super::skipped::{Skipped, set_members};
use crate::error::{Error, Result};
use crate::function::Function;

/// A `CoordinateCouplerConstraint`.
pub(super) struct CouplerDesc {
    pub(super) name: String,
    pub(super) at: String,
    pub(super) dependent: String,
    pub(super) independent: String,
    /// The dependent coordinate as a function of the independent one (incl. `scale_factor`).
    pub(super) function: Function,
}

/// The enforced couplers of the ConstraintSet (disabled constraints of any type are counted
/// in `skipped`; an enforced constraint of another type is an error).
pub(super) fn read_couplers(
    model: &Node,
    joints: &[JointDesc],
    skipped: &mut Skipped,
    path: &Path,
) -> Result<Vec<CouplerDesc>> {
    let declared: HashSet<&str> = joints
        .iter()
        .flat_map(|j| j.coordinates.iter().map(|c| c.name.as_str()))
        .collect();
    let mut out = Vec::new();
    for c in set_members(model, "ConstraintSet") {
        let tag = c.tag_name().name();
        let enforced = match child(&c, "isEnforced") {
            Some(_) => child_bool(&c, "isEnforced", true, path)?,
            None => !child_bool(&c, "isDisabled", false, path)?,
        };
        if !enforced {
            skipped.add("disabled constraints", tag);
            continue;
        }
        if tag != "CoordinateCouplerConstraint" {
            return Err(Error::Unsupported {
                what: format!(
                    "{}: {}: constraint type {tag} cannot be represented in rea (only CoordinateCouplerConstraint)",
                    path.display(),
                    element_path(&c)
                ),
            });
        }
        out.push(read_coupler(&c, &declared, path)?);
    }
    Ok(out)
}

/// For each dependent coordinate: the independent coordinate at the root of its chain of
/// couplers and the dependent value as a function of it.
pub(super) fn resolve_couplers(
    couplers: &[CouplerDesc],
    path: &Path,
) -> Result<HashMap<String, (String, Function)>> {
    let by_dependent: HashMap<&str, usize> = couplers
        .iter()
        .enumerate()
        .map(|(k, c)| (c.dependent.as_str(), k))
        .collect();
    let mut resolved = HashMap::new();
    for c in couplers {
        let (mut indep, mut g) = (c.dependent.clone(), Function::Identity);
        let mut seen = HashSet::new();
        while let Some(&k) = by_dependent.get(indep.as_str()) {
            if !seen.insert(k) {
                return Err(Error::xml(
                    path,
                    c.at.clone(),
                    format!(
                        "coordinate couplers form a cycle through constraint '{}'",
                        c.name
                    ),
                ));
            }
            g = Function::compose(&g, &couplers[k].function);
            indep = couplers[k].independent.clone();
        }
        resolved.insert(c.dependent.clone(), (indep, g));
    }
    Ok(resolved)
}

/// Rewrites every axis driven by a dependent coordinate to follow its independent one.
pub(super) fn fold_couplers(
    joints: &mut [JointDesc],
    resolved: &HashMap<String, (String, Function)>,
) {
    for j in joints {
        for a in &mut j.axes {
            if let Some((indep, g)) = a.coordinate.as_ref().and_then(|c| resolved.get(c)) {
                a.function = Function::compose(&a.function, g);
                a.coordinate = Some(indep.clone());
            }
        }
    }
}

/// A `CoordinateCouplerConstraint`.
fn read_coupler(c: &Node, declared: &HashSet<&str>, path: &Path) -> Result<CouplerDesc> {
    let name = required_name(c, path)?;
    let at = element_path(c);
    let indep: Vec<String> = child_text(c, "independent_coordinate_names")
        .unwrap_or_default()
        .split_whitespace()
        .map(str::to_string)
        .collect();
    let [indep] = indep.as_slice() else {
        return Err(Error::Unsupported {
            what: format!(
                "{}: {}: coupler '{name}' has {} independent coordinates (rea supports exactly one)",
                path.display(),
                child_path(c, "independent_coordinate_names"),
                indep.len()
            ),
        });
    };
    let dep = child_name(c, "dependent_coordinate_name").ok_or_else(|| {
        Error::xml(
            path,
            child_path(c, "dependent_coordinate_name"),
            "missing dependent coordinate",
        )
    })?;
    for (n, tag) in [
        (indep, "independent_coordinate_names"),
        (&dep, "dependent_coordinate_name"),
    ] {
        if !declared.contains(n.as_str()) {
            return Err(Error::xml(
                path,
                child_path(c, tag),
                format!("unknown coordinate '{n}'"),
            ));
        }
    }
    if indep == &dep {
        return Err(Error::xml(path, at, "a coordinate coupled to itself"));
    }
    let fnode = child(c, "coupled_coordinates_function")
        .and_then(|f| function_element(&f, &[]))
        .ok_or_else(|| {
            Error::xml(
                path,
                child_path(c, "coupled_coordinates_function"),
                "missing coupling function",
            )
        })?;
    let f = parse_function(&fnode, path)?;
    let scale = child_number(c, "scale_factor", path)?.unwrap_or(1.0);
    // OpenSim: dependent = scale_factor * f(independent) (checked with OpenSim 4.6).
    let g = if scale == 1.0 {
        f
    } else {
        Function::Multiplier {
            scale,
            inner: Box::new(f),
        }
    };
    Ok(CouplerDesc {
        name,
        at,
        dependent: dep,
        independent: indep.clone(),
        function: g,
    })
}
