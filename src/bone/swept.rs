//! Reference volume swept by a ball along a polyline, clipped to the block, independent of the
//! voxel code (for tests).

use super::block::BoneConfig;
use nalgebra::Vector3;
use std::collections::HashMap;

/// The `z` interval where the vertical line through `(x, y)` is within `r` of the segment
/// `p0 → p1` (the line ∩ capsule, convex hence one interval): the union of the two end-sphere
/// intervals and the cylinder interval, `[min start, max end]`.
fn capsule_interval(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    r: f64,
    x: f64,
    y: f64,
) -> Option<(f64, f64)> {
    let r2 = r * r;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let mut add = |a: f64, b: f64| {
        lo = lo.min(a);
        hi = hi.max(b);
    };
    for p in [p0, p1] {
        let d2 = (x - p.x).powi(2) + (y - p.y).powi(2);
        if d2 <= r2 {
            let s = (r2 - d2).sqrt();
            add(p.z - s, p.z + s);
        }
    }
    let d = p1 - p0;
    let dd = d.norm_squared();
    if dd > 0.0 {
        // q(z) − p0 = w + z·ez; t(z) = (w·d + z·d_z)/dd; perpendicular part u0 + z·u1.
        let w = Vector3::new(x - p0.x, y - p0.y, -p0.z);
        let wd = w.dot(&d);
        let u0 = w - d * (wd / dd);
        let u1 = Vector3::z() - d * (d.z / dd);
        let a = u1.norm_squared();
        let b = u0.dot(&u1);
        let c = u0.norm_squared() - r2;
        // Radial condition a z² + 2 b z + c ≤ 0.
        let radial = if a < 1e-12 {
            (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY))
        } else {
            let disc = b * b - a * c;
            (disc >= 0.0).then(|| {
                let s = disc.sqrt();
                ((-b - s) / a, (-b + s) / a)
            })
        };
        // Axial condition 0 ≤ t(z) ≤ 1.
        let axial = if d.z != 0.0 {
            let z0 = -wd / d.z;
            let z1 = (dd - wd) / d.z;
            Some((z0.min(z1), z0.max(z1)))
        } else {
            let t = wd / dd;
            (0.0..=1.0)
                .contains(&t)
                .then_some((f64::NEG_INFINITY, f64::INFINITY))
        };
        if let (Some(rad), Some(ax)) = (radial, axial) {
            let (s, e) = (rad.0.max(ax.0), rad.1.min(ax.1));
            if s <= e {
                add(s, e);
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// Volume of (union of balls of `radius` centred anywhere on the polyline `trajectory`, i.e.
/// also between samples) ∩ the block of `config` (`x ∈ ±L/2`, `y ∈ ±W/2`, `z ∈ [−T, 0]`), m³.
///
/// Independent of the voxel code: the block's `(x, y)` footprint is tiled by square columns of
/// side ≤ `h` (adjusted so that they tile the block exactly; midpoint rule), and along each
/// column's centre line the union of the segments' capsule intervals is measured exactly.
/// A single-point trajectory is one ball; an empty one gives 0.
pub fn swept_volume_m3(
    trajectory: &[Vector3<f64>],
    radius: f64,
    config: &BoneConfig,
    h: f64,
) -> f64 {
    if trajectory.is_empty() || radius.is_nan() || h.is_nan() || radius <= 0.0 || h <= 0.0 {
        return 0.0;
    }
    let [l, w, t] = config.size_m;
    let segments: Vec<(Vector3<f64>, Vector3<f64>)> = if trajectory.len() == 1 {
        vec![(trajectory[0], trajectory[0])]
    } else {
        trajectory.windows(2).map(|s| (s[0], s[1])).collect()
    };

    // Bucket the segments on a 2D grid of cell `radius`, each into every cell its xy bounding
    // box expanded by `radius` touches: a column then only looks at its own cell.
    let cell = radius;
    let key = |x: f64, y: f64| ((x / cell).floor() as i64, (y / cell).floor() as i64);
    let mut buckets: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (i, (a, b)) in segments.iter().enumerate() {
        let (x0, x1) = (a.x.min(b.x) - radius, a.x.max(b.x) + radius);
        let (y0, y1) = (a.y.min(b.y) - radius, a.y.max(b.y) + radius);
        xmin = xmin.min(x0);
        xmax = xmax.max(x1);
        ymin = ymin.min(y0);
        ymax = ymax.max(y1);
        let (k0, k1) = (key(x0, y0), key(x1, y1));
        for kx in k0.0..=k1.0 {
            for ky in k0.1..=k1.1 {
                buckets.entry((kx, ky)).or_default().push(i as u32);
            }
        }
    }

    let nx = (l / h).ceil() as usize;
    let ny = (w / h).ceil() as usize;
    let (hx, hy) = (l / nx as f64, w / ny as f64);
    let mut intervals: Vec<(f64, f64)> = Vec::new();
    let mut volume = 0.0;
    for ix in 0..nx {
        let x = -l / 2.0 + (ix as f64 + 0.5) * hx;
        if x < xmin || x > xmax {
            continue;
        }
        for iy in 0..ny {
            let y = -w / 2.0 + (iy as f64 + 0.5) * hy;
            if y < ymin || y > ymax {
                continue;
            }
            let Some(cands) = buckets.get(&key(x, y)) else {
                continue;
            };
            intervals.clear();
            for &i in cands {
                let (a, b) = &segments[i as usize];
                if let Some((s, e)) = capsule_interval(a, b, radius, x, y) {
                    let (s, e) = (s.max(-t), e.min(0.0));
                    if s < e {
                        intervals.push((s, e));
                    }
                }
            }
            intervals.sort_unstable_by(|p, q| p.0.total_cmp(&q.0));
            let mut length = 0.0;
            let mut current: Option<(f64, f64)> = None;
            for &(s, e) in &intervals {
                current = match current {
                    Some((cs, ce)) if s <= ce => Some((cs, ce.max(e))),
                    Some((cs, ce)) => {
                        length += ce - cs;
                        Some((s, e))
                    }
                    None => Some((s, e)),
                };
            }
            if let Some((cs, ce)) = current {
                length += ce - cs;
            }
            volume += length * hx * hy;
        }
    }
    volume
}
