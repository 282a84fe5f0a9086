//! OpenSim `Function` elements <-> [`Function`]: `LinearFunction`, `Constant`,
//! `PolynomialFunction`, `SimmSpline`, `NaturalCubicSpline` and `MultiplierFunction`.

use std::path::Path;

use roxmltree::Node;

use super::super::text::format_number;
use super::super::xml::{child, child_number, child_numbers, child_path, element_path};
use crate::error::{Error, Result};
use crate::function::Function;

/// The OpenSim function types the reader understands.
pub(super) const FUNCTION_TAGS: [&str; 6] = [
    "LinearFunction",
    "Constant",
    "PolynomialFunction",
    "SimmSpline",
    "NaturalCubicSpline",
    "MultiplierFunction",
];

/// The function element itself inside a wrapper `node`: OpenSim 4 writes the function as
/// a child of the property holder (`<LinearFunction name="function">`), OpenSim 3 inside a
/// `<function>` element. `None` when there is none.
pub(super) fn function_element<'a, 'i>(node: &Node<'a, 'i>, skip: &[&str]) -> Option<Node<'a, 'i>> {
    if let Some(wrapper) = child(node, "function") {
        return wrapper.children().find(Node::is_element);
    }
    node.children()
        .filter(Node::is_element)
        .find(|c| !skip.contains(&c.tag_name().name()))
}

/// Parses one OpenSim function element. Errors name the element: an unknown function type
/// (e.g. `GCVSpline`, `PiecewiseLinearFunction`), a missing or malformed number, spline knots
/// that are not strictly increasing.
pub(super) fn parse_function(node: &Node, path: &Path) -> Result<Function> {
    let tag = node.tag_name().name();
    let numbers = |name: &str| function_numbers(node, name, path);
    match tag {
        "LinearFunction" => match numbers("coefficients")?.as_slice() {
            [slope, intercept] => Ok(Function::Linear {
                slope: *slope,
                intercept: *intercept,
            }),
            v => Err(Error::xml(
                path,
                child_path(node, "coefficients"),
                format!("a LinearFunction has 2 coefficients (slope intercept), got {v:?}"),
            )),
        },
        "Constant" => {
            let value = child_number(node, "value", path)?.unwrap_or(0.0);
            Ok(Function::Linear {
                slope: 0.0,
                intercept: value,
            })
        }
        "PolynomialFunction" => {
            // OpenSim lists the coefficients from the highest power down.
            let mut c = numbers("coefficients")?;
            if c.is_empty() {
                return Err(Error::xml(
                    path,
                    child_path(node, "coefficients"),
                    "a PolynomialFunction needs at least one coefficient",
                ));
            }
            c.reverse();
            Ok(Function::Polynomial { coefficients: c })
        }
        "SimmSpline" | "NaturalCubicSpline" => {
            let (x, y) = (numbers("x")?, numbers("y")?);
            Function::simm_spline(x, y)
                .map_err(|e| Error::xml(path, element_path(node), e.to_string()))
        }
        "MultiplierFunction" => multiplier_function(node, path),
        other => Err(Error::xml(
            path,
            element_path(node),
            format!(
                "function type {other} is not supported (supported: {})",
                FUNCTION_TAGS.join(", ")
            ),
        )),
    }
}

/// The finite numbers of the child element `name` of a function element (required).
fn function_numbers(node: &Node, name: &str, path: &Path) -> Result<Vec<f64>> {
    let tag = node.tag_name().name();
    let v = child_numbers(node, name, path)?.ok_or_else(|| {
        Error::xml(
            path,
            child_path(node, name),
            format!("missing <{name}> of a {tag}"),
        )
    })?;
    crate::error::check_finite(&format!("{} {name}", element_path(node)), &v).map_err(|_| {
        Error::xml(
            path,
            child_path(node, name),
            format!("non-finite number in {v:?}"),
        )
    })?;
    Ok(v)
}

/// A `MultiplierFunction`: its inner `<function>` (required) times `<scale>` (default 1).
fn multiplier_function(node: &Node, path: &Path) -> Result<Function> {
    let inner = child(node, "function")
        .and_then(|f| f.children().find(Node::is_element))
        .ok_or_else(|| {
            Error::xml(
                path,
                child_path(node, "function"),
                "missing the function to multiply",
            )
        })?;
    let scale = child_number(node, "scale", path)?.unwrap_or(1.0);
    Ok(Function::Multiplier {
        scale,
        inner: Box::new(parse_function(&inner, path)?),
    })
}

/// The knots of a `SimmSpline` with the curve of the natural cubic spline `f` (knots `x`,
/// `y`): two extra knots inside each end interval.
fn natural_spline_knots(f: &Function, x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for i in 0..n {
        xs.push(x[i]);
        ys.push(y[i]);
        let end_interval = i + 1 < n && n > 2 && (i == 0 || i + 2 == n);
        if end_interval {
            for k in [1.0, 2.0] {
                let t = x[i] + k / 3.0 * (x[i + 1] - x[i]);
                xs.push(t);
                ys.push(f.eval(t).0);
            }
        }
    }
    (xs, ys)
}

fn numbers_text(v: &[f64]) -> String {
    v.iter()
        .map(|x| format_number(*x))
        .collect::<Vec<_>>()
        .join(" ")
}

/// OpenSim XML for `f` as the function of a coordinate, with element `name` attribute
/// `name` (e.g. `function`). Everything but [`Function::Composed`] with a non-affine inner
/// function has an exact OpenSim form: `Identity` and `Linear` become a `LinearFunction`,
/// `Polynomial` a `PolynomialFunction` (coefficients reversed), `SimmSpline` a `SimmSpline`
/// with the same knots, `NaturalCubicSpline` a `SimmSpline` with two extra knots inside each
/// end interval (the cubic through the first four knots is then the end piece itself, so the
/// end conditions hold for the natural spline and the interpolant is the same curve),
/// `Multiplier` a `MultiplierFunction`. Returns `None` for what cannot be written.
pub(super) fn function_xml(f: &Function, name: &str) -> Option<String> {
    let attr = if name.is_empty() {
        String::new()
    } else {
        format!(" name=\"{name}\"")
    };
    Some(match f {
        Function::Identity => {
            format!("<LinearFunction{attr}><coefficients>1 0</coefficients></LinearFunction>")
        }
        Function::Linear { slope, intercept } if *slope == 0.0 => format!(
            "<Constant{attr}><value>{}</value></Constant>",
            format_number(*intercept)
        ),
        Function::Linear { slope, intercept } => format!(
            "<LinearFunction{attr}><coefficients>{} {}</coefficients></LinearFunction>",
            format_number(*slope),
            format_number(*intercept)
        ),
        Function::Polynomial { coefficients } => {
            let mut c = coefficients.clone();
            if c.is_empty() {
                c.push(0.0);
            }
            c.reverse();
            format!(
                "<PolynomialFunction{attr}><coefficients>{}</coefficients></PolynomialFunction>",
                numbers_text(&c)
            )
        }
        Function::SimmSpline { x, y, .. } => simm_spline_xml(&attr, x, y),
        Function::NaturalCubicSpline { x, y, .. } => {
            let (xs, ys) = natural_spline_knots(f, x, y);
            simm_spline_xml(&attr, &xs, &ys)
        }
        Function::Multiplier { scale, inner } => format!(
            "<MultiplierFunction{attr}><function>{}</function><scale>{}</scale></MultiplierFunction>",
            function_xml(inner, "")?,
            format_number(*scale)
        ),
        Function::Composed { outer, inner } => return composed_xml(outer, inner, name),
    })
}

/// A `SimmSpline` element through the knots `(x, y)`; `attr` its attributes.
fn simm_spline_xml(attr: &str, x: &[f64], y: &[f64]) -> String {
    format!(
        "<SimmSpline{attr}><x>{}</x><y>{}</y></SimmSpline>",
        numbers_text(x),
        numbers_text(y)
    )
}

/// `outer(inner(x))` written as one function: a constant when the affine `inner` has slope
/// 0, else `outer` with the affine map substituted; `None` for a non-affine `inner` or an
/// `outer` that cannot take the substitution.
fn composed_xml(outer: &Function, inner: &Function, name: &str) -> Option<String> {
    let (a, b) = inner.affine()?;
    if a == 0.0 {
        return function_xml(
            &Function::Linear {
                slope: 0.0,
                intercept: outer.eval(b).0,
            },
            name,
        );
    }
    function_xml(&outer.substitute_affine(a, b)?, name)
}
