//! Inline SVG plots (no scripts, no external files) for self-contained HTML pages:
//! `report.html` ([`crate::pipeline::report`]) and the paper benchmark's figures.

use std::fmt::Write as _;

const W: f64 = 300.0;
const H: f64 = 150.0;
const PAD_L: f64 = 44.0;
const PAD_B: f64 = 22.0;

/// `s` escaped for XML text.
pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Size of a plot, px.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlotSize {
    pub w: f64,
    pub h: f64,
}

/// The small plots of `report.html`.
pub(crate) const SMALL: PlotSize = PlotSize { w: W, h: H };

/// The `<svg>` opening, title, frame and the y range labels of a plot with y range
/// `[lo, hi]`; returns the SVG so far and the y scale.
fn frame(
    size: PlotSize,
    title: &str,
    unit: &str,
    lo: f64,
    hi: f64,
) -> (String, impl Fn(f64) -> f64) {
    let PlotSize { w, h } = size;
    let sy = move |v: f64| (h - PAD_B) - (v - lo) / (hi - lo) * (h - PAD_B - 18.0);
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' viewBox='0 0 {w} {h}'>"
    );
    let _ = write!(
        s,
        "<text x='{PAD_L}' y='12' font-size='11' font-family='sans-serif'>{} [{}]</text>",
        esc(title),
        esc(unit)
    );
    let _ = write!(
        s,
        "<rect x='{PAD_L}' y='16' width='{}' height='{}' fill='none' stroke='#ccc'/>",
        w - PAD_L - 6.0,
        h - PAD_B - 16.0
    );
    for v in [hi, lo] {
        let _ = write!(
            s,
            "<text x='2' y='{}' font-size='9' font-family='sans-serif'>{}</text>",
            sy(v) + if v == hi { 4.0 } else { 0.0 },
            tick(v)
        );
    }
    (s, sy)
}

/// A y-axis label: three decimals, fewer digits for large values.
fn tick(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.3}")
    }
}

/// The legend: series names stacked in the top right corner of the frame, right-aligned
/// (below the title, which may be long).
fn legend(s: &mut String, size: PlotSize, names: &[(&str, &str)]) {
    for (k, (name, color)) in names.iter().enumerate() {
        let _ = write!(
            s,
            "<text x='{}' y='{}' font-size='9' fill='{color}' text-anchor='end' font-family='sans-serif'>{}</text>",
            size.w - 10.0,
            27.0 + 11.0 * k as f64,
            esc(name)
        );
    }
}

/// The y range of finite values, padded to a non-empty interval; `zero` includes 0.
fn y_range<'a>(values: impl Iterator<Item = &'a f64>, zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = if zero {
        (0.0, 0.0)
    } else {
        (f64::INFINITY, f64::NEG_INFINITY)
    };
    for y in values.filter(|v| v.is_finite()) {
        lo = lo.min(*y);
        hi = hi.max(*y);
    }
    if !lo.is_finite() {
        lo = 0.0;
        hi = 1.0;
    }
    if hi - lo < 1e-12 {
        hi = lo + 1.0;
    }
    (lo, hi)
}

/// One small line plot against time as inline SVG.
/// A small line plot over time (s), the `report.html` kind.
pub(crate) fn plot(
    title: &str,
    unit: &str,
    x: &[f64],
    series: &[(&str, Vec<f64>, &str)],
) -> String {
    line_plot(SMALL, title, unit, "s", x, series, false)
}

/// A line plot as SVG: `series` are (name, y per x, colour); NaN breaks a line; `dots`
/// marks every point (for few points, e.g. one per noise level). The x axis is labelled
/// with its ends in `x_unit`.
pub(crate) fn line_plot(
    size: PlotSize,
    title: &str,
    unit: &str,
    x_unit: &str,
    x: &[f64],
    series: &[(&str, Vec<f64>, &str)],
    dots: bool,
) -> String {
    let PlotSize { w, h } = size;
    let (lo, hi) = y_range(series.iter().flat_map(|(_, ys, _)| ys.iter()), dots);
    let (x0, x1) = (
        x.first().copied().unwrap_or(0.0),
        x.last().copied().unwrap_or(1.0),
    );
    let sx = |v: f64| PAD_L + (v - x0) / (x1 - x0).max(1e-12) * (w - PAD_L - 6.0);
    let (mut s, sy) = frame(size, title, unit, lo, hi);
    let _ = write!(
        s,
        "<text x='{PAD_L}' y='{}' font-size='9' font-family='sans-serif'>{x0:.2} {x_unit}</text>",
        h - 6.0
    );
    let _ = write!(
        s,
        "<text x='{}' y='{}' font-size='9' font-family='sans-serif'>{x1:.2} {x_unit}</text>",
        w - 40.0,
        h - 6.0
    );
    for (_, ys, color) in series {
        let mut d = String::new();
        let mut pen = false;
        for (xi, yi) in x.iter().zip(ys) {
            if yi.is_finite() {
                let _ = write!(
                    d,
                    "{}{:.1},{:.1} ",
                    if pen { "L" } else { "M" },
                    sx(*xi),
                    sy(*yi)
                );
                pen = true;
                if dots {
                    let _ = write!(
                        s,
                        "<circle cx='{:.1}' cy='{:.1}' r='2.5' fill='{color}'/>",
                        sx(*xi),
                        sy(*yi)
                    );
                }
            } else {
                pen = false;
            }
        }
        let _ = write!(
            s,
            "<path d='{d}' fill='none' stroke='{color}' stroke-width='1.2'/>"
        );
    }
    let names: Vec<(&str, &str)> = series.iter().map(|(n, _, c)| (*n, *c)).collect();
    legend(&mut s, size, &names);
    s.push_str("</svg>");
    s
}

/// A grouped bar chart as SVG: one group per category, one bar per series (name, value per
/// category, SD per category or empty for none, colour); SDs are drawn as whiskers.
pub(crate) fn bar_chart(
    size: PlotSize,
    title: &str,
    unit: &str,
    categories: &[&str],
    series: &[(&str, Vec<f64>, Vec<f64>, &str)],
) -> String {
    let PlotSize { w, h } = size;
    // Whisker ends on both sides (bars may be negative).
    let tops: Vec<f64> = series
        .iter()
        .flat_map(|(_, v, e, _)| {
            v.iter().enumerate().flat_map(move |(i, y)| {
                let sd = e.get(i).copied().filter(|x| x.is_finite()).unwrap_or(0.0);
                [y + sd, y - sd]
            })
        })
        .collect();
    let (lo, hi) = y_range(tops.iter(), true);
    let (mut s, sy) = frame(size, title, unit, lo, hi);
    let nc = categories.len().max(1) as f64;
    let group_w = (w - PAD_L - 6.0) / nc;
    let bar_w = group_w * 0.8 / series.len().max(1) as f64;
    for (c, name) in categories.iter().enumerate() {
        let gx = PAD_L + group_w * c as f64;
        let _ = write!(
            s,
            "<text x='{:.1}' y='{}' font-size='9' text-anchor='middle' font-family='sans-serif'>{}</text>",
            gx + group_w / 2.0,
            h - 6.0,
            esc(name)
        );
        for (k, (_, v, e, color)) in series.iter().enumerate() {
            let Some(&y) = v.get(c).filter(|y| y.is_finite()) else {
                continue;
            };
            let x = gx + group_w * 0.1 + bar_w * k as f64;
            let (top, base) = (sy(y.max(0.0)), sy(y.min(0.0)));
            let _ = write!(
                s,
                "<rect x='{x:.1}' y='{top:.1}' width='{:.1}' height='{:.1}' fill='{color}'/>",
                bar_w * 0.9,
                (base - top).max(0.5)
            );
            if let Some(&sd) = e.get(c).filter(|e| e.is_finite() && **e > 0.0) {
                let xm = x + bar_w * 0.45;
                let _ = write!(
                    s,
                    "<path d='M{xm:.1},{:.1} L{xm:.1},{:.1}' stroke='#333' stroke-width='1'/>",
                    sy(y + sd),
                    sy(y - sd)
                );
            }
        }
    }
    let names: Vec<(&str, &str)> = series.iter().map(|(n, _, _, c)| (*n, *c)).collect();
    legend(&mut s, size, &names);
    s.push_str("</svg>");
    s
}
