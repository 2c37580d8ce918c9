//! A sweep's figures (`plots/`): every metric that varies between cells against each axis
//! (the mean with its 95 % confidence bar, one series per combination of the other axes), and
//! for a sweep of two axes a heat map of each such metric's mean.

use super::summary::{CellSummary, Manifest, Stat, Summary};
use crate::output::UserError;
use crate::plot::{legend, padded, render_atomic, tick_formatter, FONT, SERIES_COLORS};
use plotters::prelude::*;
use std::path::Path;

/// Metrics that are bookkeeping, not results.
fn plotted(name: &str) -> bool {
    !(name.starts_with("samples.") || name == "steps")
}

/// A file-name-safe form of `s`.
fn safe(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    while out.contains("__") {
        out = out.replace("__", "_");
    }
    out.trim_matches('_').to_string()
}

/// Writes the figures of summary `s` into `dir`. Returns how many were written.
pub fn write_all(dir: &Path, m: &Manifest, s: &Summary) -> Result<usize, UserError> {
    if m.axes.is_empty() || s.cells.is_empty() {
        return Ok(0);
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| UserError::failure(format!("cannot create {}: {e}", dir.display())))?;
    let mut names: Vec<&String> = s.cells.iter().flat_map(|c| c.metrics.keys()).collect();
    names.sort();
    names.dedup();
    let mut written = 0;
    for name in names.into_iter().filter(|n| plotted(n)) {
        let means: Vec<f64> = s
            .cells
            .iter()
            .filter_map(|c| c.metrics.get(name).map(|st| st.mean))
            .collect();
        let (lo, hi) = means
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let varies = hi > lo
            || s.cells.iter().any(|c| {
                c.metrics
                    .get(name)
                    .is_some_and(|st| st.sd.unwrap_or(0.0) > 0.0)
            });
        if !varies {
            continue;
        }
        for (ai, _) in m.axes.iter().enumerate() {
            let file = dir.join(format!("{}_vs_{}.png", safe(name), safe(&m.axes[ai].name)));
            against_axis(&file, m, s, name, ai)
                .map_err(|e| UserError::failure(format!("{e:#}")))?;
            written += 1;
        }
        if m.axes.len() == 2 {
            let file = dir.join(format!("{}_heatmap.png", safe(name)));
            heat_map(&file, m, s, name).map_err(|e| UserError::failure(format!("{e:#}")))?;
            written += 1;
        }
    }
    Ok(written)
}

/// The label of value `i` of axis `a`.
fn value_label(m: &Manifest, a: usize, i: usize) -> String {
    m.axes[a]
        .values
        .get(i)
        .map_or(String::new(), |v| v.to_string())
}

/// Tick labels of an axis drawn as categories at 0, 1, …: the value's label at each whole
/// position, nothing between.
fn category_labels(m: &Manifest, axis: usize) -> impl Fn(&f64) -> String + '_ {
    let k = m.axes[axis].values.len();
    move |v: &f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < k {
            value_label(m, axis, i as usize)
        } else {
            String::new()
        }
    }
}

/// The cell's position on each axis.
fn at<'a>(m: &'a Manifest, c: &CellSummary) -> &'a [usize] {
    m.cells.get(c.index).map_or(&[], |ci| ci.at.as_slice())
}

/// A series of points: the other axes' positions, and (position on the axis, statistics).
type Series<'a> = (Vec<usize>, Vec<(usize, &'a Stat)>);

fn against_axis(
    path: &Path,
    m: &Manifest,
    s: &Summary,
    name: &str,
    axis: usize,
) -> anyhow::Result<()> {
    let k = m.axes[axis].values.len();
    // Series: one per combination of the other axes' values.
    // (the other axes' positions, the points (position on this axis, statistics)).
    let mut series: Vec<Series<'_>> = Vec::new();
    for c in &s.cells {
        let Some(st) = c.metrics.get(name) else {
            continue;
        };
        let pos = at(m, c);
        if pos.len() != m.axes.len() {
            continue;
        }
        let others: Vec<usize> = pos
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != axis)
            .map(|(_, v)| *v)
            .collect();
        match series.iter_mut().find(|(o, _)| *o == others) {
            Some((_, pts)) => pts.push((pos[axis], st)),
            None => series.push((others, vec![(pos[axis], st)])),
        }
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts) in &series {
        for (_, st) in pts {
            let [a, b] = st.ci95.unwrap_or([st.mean, st.mean]);
            lo = lo.min(a).min(st.mean);
            hi = hi.max(b).max(st.mean);
        }
    }
    let (y0, y1) = padded(lo, hi, 0.08);
    let n = series.len();
    let title = format!("{} ({}): {name}", m.sweep, axis_desc(m, axis));
    render_atomic(path, (1100, 700), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&title, (FONT, 22))
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(90)
            .build_cartesian_2d(-0.5..(k as f64 - 0.5), y0..y1)?;
        let y_fmt = tick_formatter(y0, y1);
        let x_fmt = category_labels(m, axis);
        chart
            .configure_mesh()
            .x_desc(m.axes[axis].name.as_str())
            .y_desc(format!("{name} (mean, 95 % CI)"))
            .x_labels(4 * k + 1)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (si, (others, pts)) in series.iter().enumerate() {
            let color = SERIES_COLORS[si % SERIES_COLORS.len()];
            let dx = if n > 1 {
                (si as f64 - (n as f64 - 1.0) / 2.0) * (0.3 / n as f64)
            } else {
                0.0
            };
            let mut pts = pts.clone();
            pts.sort_by_key(|(x, _)| *x);
            let line: Vec<(f64, f64)> = pts
                .iter()
                .map(|(x, st)| (*x as f64 + dx, st.mean))
                .collect();
            let label = if others.is_empty() {
                format!("mean over {} seeds", pts.first().map_or(0, |p| p.1.n))
            } else {
                others
                    .iter()
                    .zip(m.axes.iter().enumerate().filter(|(i, _)| *i != axis))
                    .map(|(v, (ai, _))| format!("{} = {}", m.axes[ai].name, value_label(m, ai, *v)))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            chart
                .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 25, y)], color.stroke_width(2))
                });
            chart.draw_series(line.iter().map(|&p| Circle::new(p, 5, color.filled())))?;
            for (x, st) in &pts {
                if let Some([a, b]) = st.ci95 {
                    let x = *x as f64 + dx;
                    let w = 0.04;
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(x, a), (x, b)],
                        color.stroke_width(2),
                    )))?;
                    for y in [a, b] {
                        chart.draw_series(std::iter::once(PathElement::new(
                            vec![(x - w, y), (x + w, y)],
                            color.stroke_width(2),
                        )))?;
                    }
                }
            }
        }
        if n > 0 {
            legend(&mut chart, 15)?;
        }
        Ok(())
    })
}

/// "axis a, 20 seeds per cell".
fn axis_desc(m: &Manifest, axis: usize) -> String {
    format!("vs {}, {} seeds per cell", m.axes[axis].name, m.seeds.len())
}

/// Viridis-like colour of `t` in [0, 1].
fn colour(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (ANCHORS.len() - 1) as f64;
    let i = (x.floor() as usize).min(ANCHORS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn heat_map(path: &Path, m: &Manifest, s: &Summary, name: &str) -> anyhow::Result<()> {
    let (kx, ky) = (m.axes[0].values.len(), m.axes[1].values.len());
    let cells: Vec<(usize, usize, f64)> = s
        .cells
        .iter()
        .filter_map(|c| {
            let pos = at(m, c);
            let st = c.metrics.get(name)?;
            (pos.len() == 2).then(|| (pos[0], pos[1], st.mean))
        })
        .collect();
    let (lo, hi) = cells
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
            (a.min(c.2), b.max(c.2))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let title = format!(
        "{}: mean {name} per cell ({} seeds each)",
        m.sweep,
        m.seeds.len()
    );
    let fmt = tick_formatter(lo, hi.max(lo + 1e-9));
    render_atomic(path, (1000, 750), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&title, (FONT, 22))
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(110)
            .build_cartesian_2d(-0.5..(kx as f64 - 0.5), -0.5..(ky as f64 - 0.5))?;
        let (fx, fy) = (category_labels(m, 0), category_labels(m, 1));
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(m.axes[0].name.as_str())
            .y_desc(m.axes[1].name.as_str())
            .x_labels(4 * kx + 1)
            .y_labels(4 * ky + 1)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .draw()?;
        for &(x, y, v) in &cells {
            let t = (v - lo) / span;
            let c = colour(t);
            let (x, y) = (x as f64, y as f64);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                c.filled(),
            )))?;
            let ink = if t > 0.6 { BLACK } else { WHITE };
            chart.draw_series(std::iter::once(Text::new(
                fmt(&v),
                (x - 0.15, y + 0.05),
                (FONT, 18).into_font().color(&ink),
            )))?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_become_file_names() {
        assert_eq!(safe("teleop.max_torque_nm[0]"), "teleop.max_torque_nm_0");
        assert_eq!(safe("robot.r_mm, robot.R_mm"), "robot.r_mm_robot.R_mm");
        assert!(!plotted("samples.path") && plotted("errors.depth_mm"));
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
    }
}
