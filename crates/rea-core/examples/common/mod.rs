//! Shared by the timing examples (`kernel_timing`, `merged_nodes_bound`).

use std::time::Instant;

/// The minimum over `batches` batches of `calls` calls of the mean time per call, µs, after
/// a warm-up of `calls` calls (under load a batch longer than a time slice is always
/// interrupted, so batches are short and the minimum is kept).
pub fn min_per_call_us(mut f: impl FnMut(), calls: usize, batches: usize) -> f64 {
    for _ in 0..calls {
        f();
    }
    let mut best = f64::INFINITY;
    for _ in 0..batches {
        let t0 = Instant::now();
        for _ in 0..calls {
            f();
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e6 / calls as f64);
    }
    best
}

/// Command-line argument `i` as a count >= 1, `default` when absent; `usage` names the
/// program's arguments in the error.
pub fn count_arg(i: usize, default: usize, usage: &str) -> Result<usize, String> {
    match std::env::args().nth(i) {
        None => Ok(default),
        Some(s) => match s.parse::<usize>() {
            Ok(v) if v >= 1 => Ok(v),
            _ => Err(format!(
                "argument {i}: '{s}' is not a count >= 1 (usage: {usage})"
            )),
        },
    }
}
