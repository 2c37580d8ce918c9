//! PNG figures of the bench (plotters, bitmap backend).
//!
//! * Text uses the embedded DejaVu Sans (`assets/DejaVuSans.ttf`), registered once under the
//!   family names `"sans-serif"` (plotters' default family, used by axis labels it draws on its
//!   own) and `"DejaVu Sans"`. No system font is needed.
//! * Every file is written atomically: the figure is rendered to `<stem>.tmp.png` next to the
//!   target and renamed over it only when rendering succeeded; on failure the temporary file is
//!   removed. (The temporary name must end in `.png`: plotters' bitmap backend picks the
//!   encoder from the file extension, so `path.with_extension("png.tmp")` cannot be used.)
//! * Point coordinates are in mm.

use crate::optimize::OptResult;
use anyhow::{bail, Context};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Family name under which the embedded font is registered (plotters' default family).
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/DejaVuSans.ttf"
));

fn ensure_font() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
            && register_font("DejaVu Sans", FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if !ok {
        bail!("the embedded font assets/DejaVuSans.ttf could not be loaded");
    }
    Ok(())
}

/// The dexterity classes of the master paper's plots (1/κ): poor < 0.2 (red),
/// medium 0.2–0.5 (amber: pure yellow is unreadable on white), good ≥ 0.5 (green).
pub fn dexterity_classes() -> [(f64, f64, &'static str, RGBColor); 3] {
    [
        (
            f64::NEG_INFINITY,
            0.2,
            "poor (1/κ < 0.2)",
            RGBColor(215, 40, 40),
        ),
        (0.2, 0.5, "medium (0.2 ≤ 1/κ < 0.5)", RGBColor(235, 175, 0)),
        (
            0.5,
            f64::INFINITY,
            "good (1/κ ≥ 0.5)",
            RGBColor(30, 150, 60),
        ),
    ]
}

/// Temporary file for an atomic write: `dir/name.png` → `dir/name.tmp.png`.
fn tmp_path(path: &Path) -> PathBuf {
    path.with_extension("tmp.png")
}

pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Render into a temporary PNG and rename it over `path` on success.
pub(crate) fn render_atomic<F>(path: &Path, size: (u32, u32), draw: F) -> anyhow::Result<()>
where
    F: FnOnce(&Area<'_>) -> anyhow::Result<()>,
{
    ensure_font()?;
    let tmp = tmp_path(path);
    let result = (|| -> anyhow::Result<()> {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()
            .with_context(|| format!("writing {}", tmp.display()))?;
        Ok(())
    })();
    match result {
        Ok(()) => std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display())),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e.context(format!("rendering {}", path.display())))
        }
    }
}

/// A chart with f64 axes on the bitmap backend.
pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend of a chart's labelled series: a framed box in the upper right, text at `size`.
pub(crate) fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, size: u32) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .label_font((FONT, size))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

/// Colours for successive series (dark enough for lines on white).
pub(crate) const SERIES_COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// `[lo, hi]` padded by `frac` of the span; degenerate or empty ranges become a unit range.
pub(crate) fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()).max(1.0) {
        let d = 0.5 * lo.abs().max(1.0) * 0.1;
        return (lo - d, hi + d);
    }
    (lo - frac * span, hi + frac * span)
}

/// Expand the two ranges about their centres so one data unit has the same length in pixels
/// on both axes of a plotting area of `w × h` pixels.
fn equal_aspect(x: (f64, f64), y: (f64, f64), w: f64, h: f64) -> ((f64, f64), (f64, f64)) {
    let u = ((x.1 - x.0) / w).max((y.1 - y.0) / h);
    let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
    (
        (cx - 0.5 * u * w, cx + 0.5 * u * w),
        (cy - 0.5 * u * h, cy + 0.5 * u * h),
    )
}

/// Tick labels with as many decimals as the axis span needs (no "250.0").
pub(crate) fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let span = (hi - lo).abs();
    let decimals = if span >= 50.0 {
        0
    } else if span >= 5.0 {
        1
    } else if span >= 0.5 {
        2
    } else {
        (-(span.max(1e-12)).log10()).ceil() as usize + 2
    };
    move |v: &f64| {
        let t = format!("{v:.decimals$}");
        // Avoid "-0" / "-0.0".
        if t.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            t.trim_start_matches('-').to_string()
        } else {
            t
        }
    }
}

/// A horizontal legend (coloured disc + label per entry) centred in `band`.
fn legend_row(band: &Area<'_>, entries: &[(String, RGBColor)]) -> anyhow::Result<()> {
    let style = TextStyle::from((FONT, 18).into_font()).color(&BLACK);
    let (w, h) = band.dim_in_pixel();
    let gap = 36i32;
    let widths: Vec<i32> = entries
        .iter()
        .map(|(label, _)| {
            band.estimate_text_size(label, &style)
                .map(|(tw, _)| tw as i32 + 18)
                .unwrap_or(100)
        })
        .collect();
    let total: i32 = widths.iter().sum::<i32>() + gap * (entries.len() as i32 - 1).max(0);
    let mut x = ((w as i32 - total) / 2).max(5);
    let y = h as i32 / 2;
    for ((label, color), tw) in entries.iter().zip(widths) {
        band.draw(&Circle::new((x + 6, y), 7, color.filled()))?;
        band.draw(&Text::new(
            label.clone(),
            (x + 18, y),
            style.pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Center,
            )),
        ))?;
        x += tw + gap;
    }
    Ok(())
}

/// Best (solid) and mean (dashed) fitness per generation of each result, 1200 × 700 px.
/// Non-finite values (no feasible individual) are left out.
pub fn evolution_png(path: &Path, title: &str, results: &[&OptResult]) -> anyhow::Result<()> {
    let finite = |v: f64| v.is_finite().then_some(v);
    let values = results
        .iter()
        .flat_map(|r| r.history.iter())
        .flat_map(|g| [finite(g.best), finite(g.mean)])
        .flatten();
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (y0, y1) = padded(lo, hi, 0.05);
    let g_max = results
        .iter()
        .flat_map(|r| r.history.iter().map(|g| g.generation))
        .max()
        .unwrap_or(1)
        .max(1);

    render_atomic(path, (1200, 700), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 28))
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..g_max as f64, y0..y1)?;
        let y_fmt = tick_formatter(y0, y1);
        chart
            .configure_mesh()
            .x_desc("generation")
            .y_desc("fitness (minimised)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&y_fmt)
            .label_style((FONT, 17))
            .axis_desc_style((FONT, 20))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (i, r) in results.iter().enumerate() {
            let color = SERIES_COLORS[i % SERIES_COLORS.len()];
            let name = format!("{} seed {}", r.optimizer, r.seed);
            let best: Vec<(f64, f64)> = r
                .history
                .iter()
                .filter(|g| g.best.is_finite())
                .map(|g| (g.generation as f64, g.best))
                .collect();
            let mean: Vec<(f64, f64)> = r
                .history
                .iter()
                .filter(|g| g.mean.is_finite())
                .map(|g| (g.generation as f64, g.mean))
                .collect();
            chart
                .draw_series(LineSeries::new(best, color.stroke_width(3)))?
                .label(format!("{name}: best"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3))
                });
            chart
                .draw_series(DashedLineSeries::new(
                    mean,
                    8,
                    5,
                    color.mix(0.8).stroke_width(2),
                ))?
                .label(format!("{name}: population mean (feasible)"))
                .legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 30, y)], 6, 4, color.stroke_width(2))
                });
        }
        if !results.is_empty() {
            legend(&mut chart, 17)?;
        }
        Ok(())
    })
}

/// Two panels, X–Y and X–Z projections of a point cloud (mm), 1400 × 700 px, equal scales on
/// both axes of a panel.
///
/// With `values`, point `i` is coloured by the first class `(lo, hi, label, colour)` with
/// `lo ≤ values[i] < hi`; points in no class (or with a NaN value) are drawn grey as "other".
/// Classes are drawn in the given order (later ones on top). With `values = None` all points
/// take the colour of `classes[0]` (with its label), or blue "points" if `classes` is empty.
/// A legend row under the title gives the colour and count of each class.
pub fn scatter_projections_png(
    path: &Path,
    title: &str,
    points: &[[f64; 3]],
    values: Option<&[f64]>,
    classes: &[(f64, f64, &str, RGBColor)],
    axis_labels: [&str; 3],
) -> anyhow::Result<()> {
    if let Some(v) = values {
        if v.len() != points.len() {
            bail!(
                "scatter_projections_png: {} values for {} points",
                v.len(),
                points.len()
            );
        }
    }
    // groups[k] = indices of the points of group k; the last group is "other".
    let (group_style, groups): (Vec<(String, RGBColor)>, Vec<Vec<usize>>) = match values {
        None => {
            let (label, color) = classes
                .first()
                .map(|c| (c.2.to_string(), c.3))
                .unwrap_or(("points".to_string(), RGBColor(31, 119, 180)));
            (vec![(label, color)], vec![(0..points.len()).collect()])
        }
        Some(v) => {
            let mut groups = vec![Vec::new(); classes.len() + 1];
            for (i, &val) in v.iter().enumerate() {
                let k = classes
                    .iter()
                    .position(|c| c.0 <= val && val < c.1)
                    .unwrap_or(classes.len());
                groups[k].push(i);
            }
            let mut style: Vec<(String, RGBColor)> =
                classes.iter().map(|c| (c.2.to_string(), c.3)).collect();
            style.push(("other".to_string(), RGBColor(150, 150, 150)));
            (style, groups)
        }
    };
    let finite = |p: &[f64; 3]| p.iter().all(|c| c.is_finite());
    let range = |k: usize| {
        let (lo, hi) = points
            .iter()
            .filter(|p| finite(p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p[k]), b.max(p[k]))
            });
        padded(lo, hi, 0.05)
    };
    let ranges = [range(0), range(1), range(2)];
    let n_total = points.len();

    // Legend entries (an empty "other" group is left out).
    let legend: Vec<(String, RGBColor)> = group_style
        .iter()
        .zip(&groups)
        .enumerate()
        .filter(|(g, (_, idx))| !(idx.is_empty() && *g == groups.len() - 1 && groups.len() > 1))
        .map(|(_, ((label, color), idx))| (format!("{label}: {} pts", idx.len()), *color))
        .collect();

    render_atomic(path, (1400, 700), |root| {
        let body = root.titled(title, (FONT, 28))?;
        let (band, body) = body.split_vertically(34);
        legend_row(&band, &legend)?;
        let panels = body.split_evenly((1, 2));
        for (area, k) in panels.iter().zip([1usize, 2]) {
            let (w, h) = area.dim_in_pixel();
            // Plot size = panel − margins (2·15) − y labels (80) / x labels (55) − caption.
            let (xr, yr) = equal_aspect(
                ranges[0],
                ranges[k],
                (w as f64 - 30.0 - 80.0).max(50.0),
                (h as f64 - 30.0 - 55.0 - 30.0).max(50.0),
            );
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{}–{} projection", axis_labels[0], axis_labels[k]),
                    (FONT, 22),
                )
                .margin(15)
                .x_label_area_size(55)
                .y_label_area_size(80)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
            let (x_fmt, y_fmt) = (tick_formatter(xr.0, xr.1), tick_formatter(yr.0, yr.1));
            chart
                .configure_mesh()
                .x_desc(format!("{} (mm)", axis_labels[0]))
                .y_desc(format!("{} (mm)", axis_labels[k]))
                .x_labels(8)
                .y_labels(8)
                .x_label_formatter(&x_fmt)
                .y_label_formatter(&y_fmt)
                .label_style((FONT, 16))
                .axis_desc_style((FONT, 18))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            // "other" first (behind), then the classes in order.
            let order: Vec<usize> = if groups.len() > 1 {
                std::iter::once(groups.len() - 1)
                    .chain(0..groups.len() - 1)
                    .collect()
            } else {
                vec![0]
            };
            let radius = if n_total > 50_000 { 1 } else { 2 };
            for g in order {
                let color = group_style[g].1;
                let idx = &groups[g];
                chart.draw_series(
                    idx.iter()
                        .map(|&i| &points[i])
                        .filter(|p| finite(p))
                        .map(|p| Circle::new((p[0], p[k]), radius, color.filled())),
                )?;
            }
        }
        Ok(())
    })
}

/// The small charts of a grid (z-slices, sections): their margin, x- and y-label areas and
/// caption height (px).
const CELL_MARGIN: u32 = 8;
const CELL_X_LABELS: u32 = 40;
const CELL_Y_LABELS: u32 = 55;
const CELL_CAPTION: u32 = 30;

/// The plot area (px) of a grid chart in a cell of `w` × `h`.
fn cell_plot_area(w: u32, h: u32) -> (f64, f64) {
    (
        (w - 2 * CELL_MARGIN - CELL_Y_LABELS) as f64,
        (h - 2 * CELL_MARGIN - CELL_X_LABELS - CELL_CAPTION) as f64,
    )
}

/// A grid chart on `area` with `caption`, over `xr` × `yr` (mm).
fn cell_chart<'a, 'b>(
    area: &'a Area<'b>,
    caption: String,
    xr: (f64, f64),
    yr: (f64, f64),
) -> anyhow::Result<Chart<'a, 'b>> {
    Ok(ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(CELL_MARGIN)
        .x_label_area_size(CELL_X_LABELS)
        .y_label_area_size(CELL_Y_LABELS)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?)
}

/// A grid of z-slices of a point set (e.g. the sample points of the handheld good workspace
/// that lie in thin z-layers), one cell of 360 × 360 px per slice, common equal-scale x–y
/// ranges. `slices[i] = (z in mm, points [x, y] in mm)`. With `sphere = Some((centre, radius))`
/// the cross-section of that sphere (e.g. the required 10 mm workspace sphere) is outlined in
/// each slice it cuts.
pub fn slices_png(
    path: &Path,
    title: &str,
    slices: &[(f64, Vec<[f64; 2]>)],
    axis_labels: [&str; 2],
    sphere: Option<([f64; 3], f64)>,
) -> anyhow::Result<()> {
    if slices.is_empty() {
        bail!("slices_png: no slice to draw");
    }
    let n = slices.len();
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let cell = 360u32;
    let title_h = 50u32;
    let size = (cols as u32 * cell, rows as u32 * cell + title_h);

    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut grow = |p: [f64; 2]| {
        if p.iter().all(|c| c.is_finite()) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    };
    for (_, pts) in slices {
        pts.iter().for_each(|&p| grow(p));
    }
    if let Some((c, r)) = sphere {
        grow([c[0] - r, c[1] - r]);
        grow([c[0] + r, c[1] + r]);
    }
    let xr = padded(lo[0], hi[0], 0.05);
    let yr = padded(lo[1], hi[1], 0.05);
    let (pw, ph) = cell_plot_area(cell, cell);
    let (xr, yr) = equal_aspect(xr, yr, pw, ph);

    let (x_fmt, y_fmt) = (tick_formatter(xr.0, xr.1), tick_formatter(yr.0, yr.1));
    render_atomic(path, size, |root| {
        let body = root.titled(title, (FONT, 26))?;
        let cells = body.split_evenly((rows, cols));
        for (i, (z, pts)) in slices.iter().enumerate() {
            let caption = format!("z = {z:.1} mm  ({} pts)", pts.len());
            let mut chart = cell_chart(&cells[i], caption, xr, yr)?;
            chart
                .configure_mesh()
                .x_desc(format!("{} (mm)", axis_labels[0]))
                .y_desc(format!("{} (mm)", axis_labels[1]))
                .label_style((FONT, 13))
                .axis_desc_style((FONT, 14))
                .x_labels(6)
                .y_labels(6)
                .x_label_formatter(&x_fmt)
                .y_label_formatter(&y_fmt)
                .light_line_style(RGBColor(240, 240, 240))
                .draw()?;
            let green = RGBColor(30, 150, 60);
            chart.draw_series(
                pts.iter()
                    .filter(|p| p.iter().all(|c| c.is_finite()))
                    .map(|p| Circle::new((p[0], p[1]), 2, green.filled())),
            )?;
            if let Some((c, r)) = sphere {
                let dz = z - c[2];
                if dz.abs() < r {
                    let rr = (r * r - dz * dz).sqrt();
                    let ring = (0..=120).map(|t| {
                        let a = std::f64::consts::TAU * t as f64 / 120.0;
                        (c[0] + rr * a.cos(), c[1] + rr * a.sin())
                    });
                    chart.draw_series(LineSeries::new(ring, BLACK.stroke_width(2)))?;
                }
            }
        }
        Ok(())
    })
}

/// The colour of a label in [`label_slices_png`]: the phantom's (1 cortical, 2 cancellous,
/// 3 dura, 4 nerve roots) and `run --drilled`'s removed bone (10); any other label grey.
fn label_colour(label: u8) -> RGBColor {
    match label {
        1 => RGBColor(150, 120, 70),
        2 => RGBColor(232, 214, 170),
        3 => RGBColor(210, 40, 40),
        4 => RGBColor(240, 150, 30),
        10 => RGBColor(40, 120, 230),
        _ => RGBColor(150, 150, 150),
    }
}

/// Two sections of a label volume (m, its frame), side by side: the axial plane `x = x_m`
/// (y across, z up) and the sagittal plane `y = y_m` (x across, z up), sampled at the
/// volume's finest spacing over the extent of its non-zero labels; `line`, if given, is drawn
/// in the sagittal panel (the polyline through its `(x, z)` points, m), e.g. a planned path. A legend names the
/// labels shown.
pub fn label_slices_png(
    path: &Path,
    title: &str,
    vol: &crate::anatomy::LabelVolume,
    x_m: f64,
    y_m: f64,
    line: Option<&[[f64; 2]]>,
) -> anyhow::Result<()> {
    let inv = vol
        .inverse_affine()
        .context("the volume's affine is singular")?;
    let all: Vec<u8> = (1..=255).collect();
    let (lo, hi) = vol.bounds_of(&all).context("the volume holds no label")?;
    let h = vol
        .spacing_m()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let at = |x: f64, y: f64, z: f64| vol.label_at(&inv, &nalgebra::Point3::new(x, y, z));
    let names = [
        (1u8, "cortical bone"),
        (2, "cancellous bone"),
        (3, "dura"),
        (4, "nerve roots"),
        (10, "removed"),
    ];
    let hist = vol.histogram();
    let (w, hgt) = (1400u32, 760u32);
    render_atomic(path, (w, hgt), |root| {
        let body = root.titled(title, (FONT, 26))?;
        let (panels, band) = body.split_vertically(hgt - 100);
        let halves = panels.split_evenly((1, 2));
        // (panel, caption, across range, the label at (u, z)).
        type At<'f> = Box<dyn Fn(f64, f64) -> u8 + 'f>;
        let views: [(&str, (f64, f64), At); 2] = [
            (
                "axial, x = {} mm (y across, z up)",
                (lo.y, hi.y),
                Box::new(|u, z| at(x_m, u, z)),
            ),
            (
                "sagittal, y = {} mm (x across, z up)",
                (lo.x, hi.x),
                Box::new(|u, z| at(u, y_m, z)),
            ),
        ];
        for (k, (caption, across, label)) in views.into_iter().enumerate() {
            let at_mm = if k == 0 { x_m } else { y_m } * 1e3;
            let xr = (across.0 * 1e3, across.1 * 1e3);
            let yr = (lo.z * 1e3, hi.z * 1e3);
            // Each half: the picture less the title (50) and the legend's band (100).
            let (pw, ph) = cell_plot_area(w / 2, hgt - 100 - 50);
            let (xr, yr) = equal_aspect(padded(xr.0, xr.1, 0.03), padded(yr.0, yr.1, 0.03), pw, ph);
            let caption = caption.replace("{}", &format!("{at_mm:.1}"));
            let mut chart = cell_chart(&halves[k], caption, xr, yr)?;
            chart
                .configure_mesh()
                .x_desc(if k == 0 { "y (mm)" } else { "x (mm)" })
                .y_desc("z (mm)")
                .label_style((FONT, 13))
                .axis_desc_style((FONT, 14))
                .light_line_style(RGBColor(240, 240, 240))
                .draw()?;
            let nu = ((across.1 - across.0) / h).ceil() as usize;
            let nz = ((hi.z - lo.z) / h).ceil() as usize;
            let mut cells = Vec::new();
            for a in 0..nu {
                for b in 0..nz {
                    let (u, z) = (across.0 + (a as f64 + 0.5) * h, lo.z + (b as f64 + 0.5) * h);
                    let l = label(u, z);
                    if l != 0 {
                        let (u0, z0) = ((u - 0.5 * h) * 1e3, (z - 0.5 * h) * 1e3);
                        cells.push(Rectangle::new(
                            [(u0, z0), (u0 + h * 1e3, z0 + h * 1e3)],
                            label_colour(l).filled(),
                        ));
                    }
                }
            }
            chart.draw_series(cells)?;
            if let (1, Some(points)) = (k, line) {
                chart.draw_series(LineSeries::new(
                    points.iter().map(|p| (p[0] * 1e3, p[1] * 1e3)),
                    RGBColor(30, 160, 60).stroke_width(3),
                ))?;
            }
        }
        let mut entries: Vec<(String, RGBColor)> = names
            .iter()
            .filter(|(l, _)| hist[*l as usize] > 0)
            .map(|(l, n)| (format!("{l} {n}"), label_colour(*l)))
            .collect();
        if line.is_some() {
            entries.push(("planned path".into(), RGBColor(30, 160, 60)));
        }
        legend_row(&band, &entries)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimize::{GenStats, OptResult};

    fn temp_dir(name: &str) -> PathBuf {
        static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let dir = std::env::temp_dir().join(format!(
            "surgbench_plot_{name}_{}_{nanos}_{k}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// PNG signature, IHDR width/height, and a final IEND chunk.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert!(bytes.len() > 1000, "PNG too small: {} bytes", bytes.len());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
        assert_eq!(&bytes[12..16], b"IHDR");
        assert_eq!(&bytes[bytes.len() - 8..bytes.len() - 4], b"IEND");
        let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
        (be(16), be(20))
    }

    fn assert_no_tmp(dir: &Path) {
        for e in std::fs::read_dir(dir).unwrap() {
            let name = e.unwrap().file_name();
            assert!(
                !name.to_string_lossy().contains(".tmp"),
                "temporary file left: {name:?}"
            );
        }
    }

    fn fake_result(optimizer: &str, seed: u64, scale: f64) -> OptResult {
        let history: Vec<GenStats> = (0..=50)
            .map(|g| GenStats {
                generation: g,
                best: scale * (1.0 + (-(g as f64) / 10.0).exp()),
                mean: if g < 2 {
                    f64::INFINITY
                } else {
                    scale * (1.5 + (-(g as f64) / 15.0).exp())
                },
                evaluations: 200 + 160 * g,
            })
            .collect();
        OptResult {
            best_x: vec![20.0, 38.0, 53.0],
            best_f: history.last().unwrap().best,
            evaluations: history.last().unwrap().evaluations,
            history,
            optimizer: optimizer.to_string(),
            seed,
        }
    }

    #[test]
    fn evolution_png_renders() {
        let dir = temp_dir("evolution");
        let path = dir.join("evolution.png");
        let a = fake_result("GA", 1, 1.0);
        let b = fake_result("DE", 1, 0.9);
        evolution_png(&path, "Fitness evolution (1 − η)", &[&a, &b]).unwrap();
        assert_eq!(png_size(&path), (1200, 700));
        // Overwriting an existing file works too.
        evolution_png(&path, "again", &[&a]).unwrap();
        assert_eq!(png_size(&path), (1200, 700));
        assert_no_tmp(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn scatter_png_renders_with_and_without_classes() {
        let dir = temp_dir("scatter");
        let mut pts = Vec::new();
        let mut vals = Vec::new();
        for i in 0..3000 {
            let t = i as f64 * 0.01;
            let p = [
                300.0 * t.cos() * (0.5 + 0.5 * (3.0 * t).sin()),
                300.0 * t.sin(),
                -100.0 + 200.0 * (0.7 * t).sin(),
            ];
            pts.push(p);
            vals.push(if i % 97 == 0 {
                f64::NAN
            } else {
                (i % 10) as f64 / 10.0
            });
        }
        let classes = dexterity_classes();
        let path = dir.join("scatter.png");
        scatter_projections_png(
            &path,
            "Master workspace, dexterity 1/κ",
            &pts,
            Some(&vals),
            &classes,
            ["x", "y", "z"],
        )
        .unwrap();
        assert_eq!(png_size(&path), (1400, 700));
        let path2 = dir.join("plain.png");
        scatter_projections_png(&path2, "plain", &pts, None, &[], ["x", "y", "z"]).unwrap();
        assert_eq!(png_size(&path2), (1400, 700));
        // Mismatched values: an error, and no file left behind.
        let path3 = dir.join("bad.png");
        assert!(scatter_projections_png(
            &path3,
            "bad",
            &pts,
            Some(&vals[..10]),
            &classes,
            ["x", "y", "z"]
        )
        .is_err());
        assert!(!path3.exists());
        // Empty cloud still renders axes.
        let path4 = dir.join("empty.png");
        scatter_projections_png(&path4, "empty", &[], None, &[], ["x", "y", "z"]).unwrap();
        assert_eq!(png_size(&path4), (1400, 700));
        assert_no_tmp(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn slices_png_renders() {
        let dir = temp_dir("slices");
        let slices: Vec<(f64, Vec<[f64; 2]>)> = (0..6)
            .map(|k| {
                let z = 170.0 + 3.0 * k as f64;
                let r = 12.0 - (k as f64 - 2.5).abs() * 2.0;
                let mut pts = Vec::new();
                for i in -15..=15 {
                    for j in -15..=15 {
                        let (x, y) = (i as f64, j as f64);
                        if x * x + y * y <= r * r {
                            pts.push([x, y]);
                        }
                    }
                }
                (z, pts)
            })
            .collect();
        let path = dir.join("slices.png");
        slices_png(
            &path,
            "Good workspace slices",
            &slices,
            ["x", "y"],
            Some(([0.0, 0.0, 177.5], 10.0)),
        )
        .unwrap();
        // 6 slices → 3 columns × 2 rows of 360 px plus a 50 px title band.
        assert_eq!(png_size(&path), (1080, 770));
        assert!(slices_png(&dir.join("none.png"), "none", &[], ["x", "y"], None).is_err());
        assert_no_tmp(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn failed_write_leaves_no_file() {
        let dir = temp_dir("fail");
        let path = dir.join("missing_subdir").join("evolution.png");
        let a = fake_result("GA", 1, 1.0);
        assert!(evolution_png(&path, "x", &[&a]).is_err());
        assert!(!path.exists());
        assert!(!tmp_path(&path).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Renders real GA/DE histories and the test clouds into a kept directory for a visual
    /// check: `cargo test --release --lib plot::tests::preview -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn preview() {
        use crate::optimize::{de, ga, Bounds, DeSettings, GaSettings};
        let dir = std::env::temp_dir().join("surgbench_plot_preview");
        std::fs::create_dir_all(&dir).unwrap();
        let rastrigin = |x: &[f64]| -> Option<f64> {
            Some(
                30.0 + x
                    .iter()
                    .map(|a| a * a - 10.0 * (std::f64::consts::TAU * a).cos())
                    .sum::<f64>(),
            )
        };
        let b = Bounds::new(&[("a", -5.12, 5.12), ("b", -5.12, 5.12), ("c", -5.12, 5.12)]);
        let g = ga(&rastrigin, &b, &GaSettings::paper_handheld(), 1, false);
        let d = de(&rastrigin, &b, &DeSettings::new(200, 100), 1, false);
        evolution_png(
            &dir.join("evolution.png"),
            "Rastrigin 3-D: GA vs DE",
            &[&g, &d],
        )
        .unwrap();
        let mut pts = Vec::new();
        let mut vals = Vec::new();
        for i in 0..40_000 {
            let t = i as f64 * 0.0007;
            let r = 150.0 + 120.0 * (7.0 * t).sin();
            pts.push([r * t.cos(), r * t.sin(), -90.0 + 180.0 * (3.3 * t).sin()]);
            vals.push(((5.0 * t).sin() * 0.5 + 0.5).min(0.99));
        }
        scatter_projections_png(
            &dir.join("scatter.png"),
            "Master workspace coloured by dexterity 1/κ",
            &pts,
            Some(&vals),
            &dexterity_classes(),
            ["x", "y", "z"],
        )
        .unwrap();
        let slices: Vec<(f64, Vec<[f64; 2]>)> = (0..9)
            .map(|k| {
                let z = 166.0 + 3.0 * k as f64;
                let r = 14.0 - (k as f64 - 4.0).abs() * 1.5;
                let mut pts = Vec::new();
                for i in -40..=40 {
                    for j in -40..=40 {
                        let (x, y) = (i as f64 * 0.5, j as f64 * 0.5);
                        if x * x + y * y <= r * r {
                            pts.push([x, y]);
                        }
                    }
                }
                (z, pts)
            })
            .collect();
        slices_png(
            &dir.join("slices.png"),
            "Handheld good workspace, z-slices (required sphere R = 10 mm outlined)",
            &slices,
            ["x", "y"],
            Some(([0.0, 0.0, 178.0], 10.0)),
        )
        .unwrap();
        eprintln!("preview written to {}", dir.display());
    }
}
