//! When the joint model's re-detrendings have settled: the solution moved by less than the
//! tolerance, or its steps shrink so fast that all those to come stay within it.

use crate::mounting::{Params, PARAMS};

/// How far the solution may still move for the trend to count as settled: 0.001°, 1e-4 in
/// scale, 0.1 ms, 1 mm.
pub(super) const SETTLED: [f64; PARAMS] = [0.001, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3];

pub(super) fn settled(a: &Params, b: &Params) -> bool {
    let (a, b) = (a.to_array(), b.to_array());
    (0..PARAMS).all(|k| (a[k] - b[k]).abs() < SETTLED[k])
}

/// Whether the re-detrendings converge geometrically, each step at most half the one before
/// in every parameter, fast enough that all the steps still to come (a geometric series,
/// step·r/(1 − r)) stay within [`SETTLED`]: the re-detrending that would only confirm it is
/// saved. On the default simulated line the z lever arm moved by 0.249, 0.0053 and 0.0001 m
/// in its second to fourth re-detrendings (r ≈ 0.02): the fourth is not needed.
pub(super) fn settles_within_tolerance(before: &[f64; PARAMS], last: &[f64; PARAMS]) -> bool {
    (0..PARAMS).all(|k| {
        let (b, l) = (before[k].abs(), last[k].abs());
        if l < 1e-3 * SETTLED[k] {
            return true;
        }
        let r = l / b;
        r.is_finite() && r <= 0.5 && l * r / (1.0 - r) < SETTLED[k]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn re_detrendings_stop_only_where_the_steps_to_come_stay_within_the_tolerance() {
        // The default line's second and third steps (α, s, τ, dx, dy, dz): the z lever arm
        // 0.249 m then 0.0053 m, r ≈ 0.02, so the rest is about 0.0001 m.
        let second = [0.006731, 0.000337, -0.00001, 0.000599, 0.001628, 0.248724];
        let third = [0.000069, 0.000007, 0.0, -0.000015, 0.000007, 0.005288];
        assert!(settles_within_tolerance(&second, &third));
        // Shrinking by only 0.9 a step: 0.0009 m now, 0.0081 m still to come.
        assert!(!settles_within_tolerance(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.001], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0009]));
        // Growing, or a parameter that moved from nothing: not settled.
        assert!(!settles_within_tolerance(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.001], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.002]));
        assert!(!settles_within_tolerance(&[0.0; PARAMS], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0009]));
        // Steps far within the tolerance settle whatever their ratio.
        assert!(settles_within_tolerance(&[0.0; PARAMS], &[1e-8; PARAMS]));
    }
}
