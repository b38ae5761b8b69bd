//! IHO S-44 (6th edition, 2020), Table 1: the total vertical uncertainty allowed at 95 %
//! confidence, TVU(d) = √(a² + (b·d)²) for depth d.

use serde::Serialize;

/// A survey order and its TVU parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Order {
    pub name: &'static str,
    pub a_m: f64,
    pub b: f64,
}

impl Order {
    /// The maximum allowable TVU at depth `depth_m`, metres.
    pub fn tvu_m(&self, depth_m: f64) -> f64 {
        (self.a_m * self.a_m + (self.b * depth_m).powi(2)).sqrt()
    }
}

/// The orders of S-44 Ed. 6.0.0, strictest first. Orders 1a and 1b share their TVU.
pub const ORDERS: [Order; 5] = [
    Order { name: "Exclusive", a_m: 0.15, b: 0.0075 },
    Order { name: "Special", a_m: 0.25, b: 0.0075 },
    Order { name: "1a", a_m: 0.5, b: 0.013 },
    Order { name: "1b", a_m: 0.5, b: 0.013 },
    Order { name: "2", a_m: 1.0, b: 0.023 },
];

/// "Special Order", "Order 1a".
pub fn display_name(order: &str) -> String {
    if order.starts_with(|c: char| c.is_ascii_digit()) {
        format!("Order {order}")
    } else {
        format!("{order} Order")
    }
}

/// The share of soundings S-44 asks to lie within the TVU.
pub const CONFIDENCE: f64 = 0.95;

/// The share of (residual, depth) pairs whose |residual| is within each order's TVU.
#[derive(Debug, Clone, Serialize)]
pub struct Compliance {
    pub order: &'static str,
    pub a_m: f64,
    pub b: f64,
    pub share_before: f64,
    pub share_after: f64,
}

pub fn shares(residuals_m: &[(f64, f64)], order: &Order) -> f64 {
    if residuals_m.is_empty() {
        return f64::NAN;
    }
    let within = residuals_m.iter().filter(|(e, d)| e.abs() <= order.tvu_m(*d)).count();
    within as f64 / residuals_m.len() as f64
}

/// Compliance of every order, before and after the correction.
pub fn compliance(before: &[(f64, f64)], after: &[(f64, f64)]) -> Vec<Compliance> {
    ORDERS
        .iter()
        .map(|o| Compliance {
            order: o.name,
            a_m: o.a_m,
            b: o.b,
            share_before: shares(before, o),
            share_after: shares(after, o),
        })
        .collect()
}

/// Shares within the TVU of every order per bin of beam angle (from the vertical, port
/// negative): the outer beams are where a roll error breaks the standard first.
#[derive(Debug, Clone, Serialize)]
pub struct AngleShares {
    /// Bin centres, degrees.
    pub angle_deg: Vec<f64>,
    /// Per bin, per order of [`ORDERS`].
    pub before: Vec<Vec<f64>>,
    pub after: Vec<Vec<f64>>,
    pub beams: Vec<usize>,
}

/// [`AngleShares`] from (residual m, depth m, angle °) triples in bins of `bin_deg`; bins with
/// fewer than `min_beams` beams are left out.
pub fn by_angle(before: &[(f64, f64, f64)], after: &[(f64, f64, f64)], bin_deg: f64, min_beams: usize) -> AngleShares {
    let bin = |a: f64| (a / bin_deg).round() as i64;
    let lo = before.iter().chain(after).map(|t| bin(t.2)).min().unwrap_or(0);
    let hi = before.iter().chain(after).map(|t| bin(t.2)).max().unwrap_or(-1);
    let mut out = AngleShares { angle_deg: vec![], before: vec![], after: vec![], beams: vec![] };
    for k in lo..=hi {
        let pick = |v: &[(f64, f64, f64)]| -> Vec<(f64, f64)> {
            v.iter().filter(|t| bin(t.2) == k).map(|t| (t.0, t.1)).collect()
        };
        let (b, a) = (pick(before), pick(after));
        if b.len() < min_beams || a.len() < min_beams {
            continue;
        }
        out.angle_deg.push(k as f64 * bin_deg);
        out.before.push(ORDERS.iter().map(|o| shares(&b, o)).collect());
        out.after.push(ORDERS.iter().map(|o| shares(&a, o)).collect());
        out.beams.push(b.len());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tvu_at_the_papers_depth() {
        // 75 m: Special √(0.25² + 0.5625²) = 0.6156 m; Order 2 √(1 + 1.725²) = 1.9939 m.
        assert!((ORDERS[1].tvu_m(75.0) - 0.61556).abs() < 1e-4);
        assert!((ORDERS[4].tvu_m(75.0) - 1.99390).abs() < 1e-4);
        let r = [(0.3, 75.0), (-0.7, 75.0), (2.5, 75.0), (0.0, 10.0)];
        assert_eq!(shares(&r, &ORDERS[1]), 0.5);
        assert_eq!(shares(&r, &ORDERS[4]), 0.75);
        let t = [(0.1, 75.0, -61.0), (2.0, 75.0, -59.0), (0.1, 75.0, 1.0), (0.1, 75.0, -1.0)];
        let a = by_angle(&t, &t, 5.0, 1);
        assert_eq!(a.angle_deg, vec![-60.0, 0.0]);
        assert_eq!(a.before[0][4], 0.5);
        assert_eq!(a.beams, vec![2, 2]);
    }
}
