//! Was the MRU re-mounted between lines? Lines are taken in survey order and grouped while
//! each new line's own α agrees with its group's (inverse-variance weighted) α within
//! `z` combined standard errors; a disagreement starts a new group. Each group is then
//! corrected with its own α.

use serde::Serialize;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LineGroup {
    pub lines: Vec<String>,
    pub alpha_deg: f64,
    pub alpha_stderr_deg: f64,
}

/// The agreement of all lines with one α: χ² of their α about the weighted mean, and its
/// degrees of freedom.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Grouping {
    pub groups: Vec<LineGroup>,
    pub chi2: f64,
    pub dof: usize,
    /// More than one group: α changed between lines.
    pub alpha_changed: bool,
}

fn weighted(lines: &[(String, f64, f64)]) -> (f64, f64) {
    let w: f64 = lines.iter().map(|l| 1.0 / (l.2 * l.2)).sum();
    let mean = lines.iter().map(|l| l.1 / (l.2 * l.2)).sum::<f64>() / w;
    (mean, 1.0 / w.sqrt())
}

/// Groups `(name, alpha_deg, stderr_deg)` of lines in survey order. Lines without a finite,
/// positive standard error join the current group.
pub fn group_lines(lines: &[(String, f64, f64)], z: f64) -> Grouping {
    let usable: Vec<(String, f64, f64)> =
        lines.iter().filter(|l| l.1.is_finite() && l.2.is_finite() && l.2 > 0.0).cloned().collect();
    let mut groups: Vec<Vec<(String, f64, f64)>> = Vec::new();
    for l in lines {
        let ok = l.1.is_finite() && l.2.is_finite() && l.2 > 0.0;
        match groups.last_mut() {
            Some(g) if !ok => g.push(l.clone()),
            Some(g) => {
                let members: Vec<_> = g.iter().filter(|m| m.2.is_finite() && m.2 > 0.0).cloned().collect();
                let agrees = members.is_empty() || {
                    let (mean, se) = weighted(&members);
                    (l.1 - mean).abs() <= z * (l.2 * l.2 + se * se).sqrt()
                };
                if agrees {
                    g.push(l.clone());
                } else {
                    groups.push(vec![l.clone()]);
                }
            }
            None => groups.push(vec![l.clone()]),
        }
    }
    let (chi2, dof) = if usable.len() >= 2 {
        let (mean, _) = weighted(&usable);
        (usable.iter().map(|l| ((l.1 - mean) / l.2).powi(2)).sum(), usable.len() - 1)
    } else {
        (0.0, 0)
    };
    let groups: Vec<LineGroup> = groups
        .into_iter()
        .map(|g| {
            let members: Vec<_> = g.iter().filter(|m| m.2.is_finite() && m.2 > 0.0).cloned().collect();
            let (alpha_deg, alpha_stderr_deg) =
                if members.is_empty() { (f64::NAN, f64::NAN) } else { weighted(&members) };
            LineGroup { lines: g.into_iter().map(|l| l.0).collect(), alpha_deg, alpha_stderr_deg }
        })
        .collect();
    Grouping { alpha_changed: groups.len() > 1, groups, chi2, dof }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l(name: &str, a: f64, se: f64) -> (String, f64, f64) {
        (name.to_string(), a, se)
    }

    #[test]
    fn a_remounted_mru_splits_the_survey() {
        let g = group_lines(&[l("a", 1.0, 0.01), l("b", 1.005, 0.01), l("c", 2.5, 0.01), l("d", 2.49, 0.01)], 3.0);
        assert!(g.alpha_changed);
        assert_eq!(g.groups.len(), 2);
        assert_eq!(g.groups[0].lines, vec!["a", "b"]);
        assert!((g.groups[1].alpha_deg - 2.495).abs() < 1e-9);
        assert!((g.groups[0].alpha_stderr_deg - 0.01 / 2f64.sqrt()).abs() < 1e-12);
        assert!(g.chi2 > 1000.0 && g.dof == 3);
    }

    #[test]
    fn consistent_lines_stay_together() {
        let g =
            group_lines(&[l("a", 2.0, 0.01), l("b", 2.012, 0.01), l("c", 1.99, 0.01), l("d", f64::NAN, f64::NAN)], 3.0);
        assert!(!g.alpha_changed);
        assert_eq!(g.groups[0].lines.len(), 4);
        assert_eq!(g.dof, 2);
    }
}
