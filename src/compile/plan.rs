//! A laminectomy plan file (`path.plan`): the points of the planned path between Q₁ and Q₂,
//! in the bone frame (mm), so that the path is the polyline Q₁ → via… → Q₂. Several passes
//! over a lamina, each deeper than the last down to the planned residual bone, are one such
//! polyline: each pass's end joins the next pass's start by a ramp (the depth step).
//!
//! ```toml
//! # Two passes over the lamina, the second 1 mm deeper (Q1 and Q2 in the scenario).
//! via_mm = [[8.0, 6.0, 9.75], [10.0, 6.0, 8.75]]
//! ```

use nalgebra::Point3;

/// The largest plan file read (a plan is a few lines).
pub const MAX_PLAN_BYTES: u64 = 1 << 20;

/// The most points a plan may hold between Q₁ and Q₂.
pub const MAX_PLAN_POINTS: usize = 10_000;

/// Reads the plan `text` for the path from `q1_mm` to `q2_mm` (bone frame, mm): its points
/// between them (m), or what is wrong, naming the field (`via_mm[2][1]`).
pub fn parse_plan(
    text: &str,
    q1_mm: [f64; 3],
    q2_mm: [f64; 3],
) -> Result<Vec<Point3<f64>>, String> {
    let doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("not TOML: {}", e.message()))?;
    if let Some(k) = doc.keys().find(|k| k.as_str() != "via_mm") {
        return Err(format!("unknown key `{k}` (a plan holds `via_mm` only)"));
    }
    let list = match doc.get("via_mm") {
        None => return Err("no `via_mm` (the points between Q1 and Q2, mm)".into()),
        Some(toml::Value::Array(a)) => a,
        Some(_) => return Err("`via_mm` must be an array of [x, y, z] points (mm)".into()),
    };
    if list.is_empty() || list.len() > MAX_PLAN_POINTS {
        return Err(format!(
            "`via_mm` holds {} points: 1 to {MAX_PLAN_POINTS}",
            list.len()
        ));
    }
    let mut points = vec![q1_mm];
    for (i, v) in list.iter().enumerate() {
        let xyz = v
            .as_array()
            .filter(|a| a.len() == 3)
            .ok_or_else(|| format!("via_mm[{i}] must be an [x, y, z] point (mm)"))?;
        let mut p = [0.0; 3];
        for (j, c) in xyz.iter().enumerate() {
            let x = match c {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(n) => *n as f64,
                _ => return Err(format!("via_mm[{i}][{j}] must be a number (mm)")),
            };
            if !(x.is_finite() && x.abs() <= 100.0) {
                return Err(format!(
                    "via_mm[{i}][{j}] = {x}: must be -100 ≤ x ≤ 100 mm (bone frame, as Q1 and Q2)"
                ));
            }
            p[j] = x;
        }
        points.push(p);
    }
    points.push(q2_mm);
    for (k, w) in points.windows(2).enumerate() {
        let d: Vec<f64> = (0..3).map(|i| w[1][i] - w[0][i]).collect();
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let across = d[0].hypot(d[1]);
        let name = |k: usize| match k {
            0 => "Q1".to_string(),
            k if k == points.len() - 1 => "Q2".to_string(),
            k => format!("via_mm[{}]", k - 1),
        };
        if !(len >= 1.0 && across >= 1.0) {
            return Err(format!(
                "the segment from {} to {} is {len:.3} mm long, {across:.3} mm in x, y: each \
                 must be at least 1 mm long and 1 mm across (its local frame's up is the bone's \
                 +z made orthogonal to it)",
                name(k),
                name(k + 1)
            ));
        }
    }
    Ok(points[1..points.len() - 1]
        .iter()
        .map(|p| Point3::new(p[0], p[1], p[2]) * 1e-3)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const Q1: [f64; 3] = [-8.0, 6.0, 9.75];
    const Q2: [f64; 3] = [-8.0, 6.0, 8.75];

    #[test]
    fn a_plan_gives_the_points_between_q1_and_q2_in_metres() {
        let v = parse_plan("via_mm = [[8, 6, 9.75], [10.0, 6.0, 8.75]]", Q1, Q2).unwrap();
        assert_eq!(v.len(), 2);
        assert!((v[1] - Point3::new(0.010, 0.006, 0.00875)).norm() < 1e-15);
    }

    #[test]
    fn a_bad_plan_names_its_field() {
        let e = |t: &str| parse_plan(t, Q1, Q2).unwrap_err();
        assert!(e("via = []").contains("unknown key `via`"));
        assert!(e("via_mm = []").contains("holds 0 points"));
        assert!(e("via_mm = [[1, 2]]").contains("via_mm[0] must be an [x, y, z]"));
        assert!(e("via_mm = [[8, 6, \"x\"]]").contains("via_mm[0][2] must be a number"));
        assert!(e("via_mm = [[8, 6, 1e9]]").contains("via_mm[0][2] = 1000000000"));
        assert!(e("via_mm = [[8, 6, nan]]").contains("via_mm[0][2] = NaN"));
        // A vertical step has no local frame.
        let v = e("via_mm = [[8, 6, 9.75], [8, 6, 8.75]]");
        assert!(v.contains("from via_mm[0] to via_mm[1]"), "{v}");
        assert!(e("via_mm = [[-8, 6, 9.75]]").contains("from Q1 to via_mm[0]"));
        assert!(e("via_mm = [[").contains("not TOML"));
    }
}
