//! The suite's plots, drawn from its cases with plotters: Table 1 in the manner of the paper's
//! Figure 9, partition time (Figure 10) and rendering rate (Figures 11 and 12).

use crate::bench::Case;
use crate::bench_partition::paper_table;
use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

const FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
const SIZE: (u32, u32) = (960, 640);
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        let bytes = std::fs::read(FONT).map_err(|e| format!("{FONT}: {e}"))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{FONT}: not a usable font"))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// An axis label: plain for moderate values, else in e-notation.
fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (0.01..10_000.0).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// A named series of (x, y) points.
type Series = (String, Vec<(f64, f64)>);

/// Draw series on log-log (or lin-log) axes: `lines` joined by lines, `marks` as crosses.
fn draw(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    log_x: bool,
    lines: &[Series],
    marks: &[Series],
) -> Result<()> {
    register_font()?;
    let all = lines.iter().chain(marks).flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in all.filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (1.0, 10.0, 1.0, 10.0);
    }
    let (x0, x1) = if log_x {
        (x0 / 1.5, x1 * 1.5)
    } else {
        (x0 - 0.5, x1 + 0.5)
    };
    let (y0, y1) = (y0 / 1.5, y1 * 1.5);
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow!("{}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut b = ChartBuilder::on(&root);
    b.caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(axes.0)
                .y_desc(axes.1)
                .label_style(("sans-serif", 14))
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .draw()
                .map_err(|e| err(&e))?;
            for (i, (name, pts)) in lines.iter().enumerate() {
                let c = COLORS[i % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                    .map_err(|e| err(&e))?
                    .label(name.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                    .map_err(|e| err(&e))?;
            }
            for (i, (name, pts)) in marks.iter().enumerate() {
                let c = COLORS[(i + lines.len()) % COLORS.len()];
                chart
                    .draw_series(pts.iter().map(|&p| Cross::new(p, 7, c.stroke_width(3))))
                    .map_err(|e| err(&e))?
                    .label(name.clone())
                    .legend(move |(x, y)| Cross::new((x + 10, y), 6, c.stroke_width(3)));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|e| err(&e))?;
        }};
    }
    if log_x {
        body!(b
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| err(&e))?);
    } else {
        body!(b
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(|e| err(&e))?);
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// (regions → tets) to Figure 9's point: (tets at 1 region, tets added per kd-tree level).
fn growth_point(row: &BTreeMap<usize, f64>) -> Option<(f64, f64)> {
    let (&r0, &t0) = row.iter().next()?;
    let (&r1, &t1) = row.iter().next_back()?;
    let levels = (r1 as f64 / r0 as f64).log2();
    (levels > 0.0 && t1 > t0).then(|| (t0, (t1 - t0) / levels))
}

/// Every plot of the suite into `dir`.
pub fn draw_all(root: &Path, cases: &[Case], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    let ok = |kind: &'static str| {
        cases
            .iter()
            .filter(move |c| c.kind == kind && c.error.is_none() && c.median.is_finite())
    };
    // Figure 9: tets added per level against data size.
    let mut ours: BTreeMap<String, BTreeMap<String, BTreeMap<usize, f64>>> = BTreeMap::new();
    for c in ok("table1") {
        if let (Some(d), Some(cut), Some(r)) = (
            c.param_str("data"),
            c.param_str("cut"),
            c.param_f64("regions"),
        ) {
            ours.entry(cut.to_string())
                .or_default()
                .entry(d.to_string())
                .or_default()
                .insert(r as usize, c.median);
        }
    }
    let mut lines = Vec::new();
    let paper = paper_table(root)?;
    let mut p: Vec<(f64, f64)> = paper.values().filter_map(growth_point).collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    lines.push(("paper (ParaView, median cut)".to_string(), p));
    for (cut, rows) in &ours {
        let mut pts: Vec<(f64, f64)> = rows.values().filter_map(growth_point).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        lines.push((format!("Tessera, cut {cut}"), pts));
    }
    draw(
        &dir.join("table1.png"),
        "Tets added per kd-tree level against data size (paper's Figure 9)",
        (
            "tets in the data set",
            "tets added per level (1 to max regions)",
        ),
        true,
        &lines,
        &[],
    )?;
    // Partition time and rendering rate against rank count, ParaView's figures as crosses.
    for (kind, unit, file, title, ylabel) in [
        (
            "partition_time",
            "s",
            "partition_time.png",
            "Partition time (paper's Figure 10)",
            "seconds (median)",
        ),
        (
            "render",
            "tets/s",
            "render_rate.png",
            "Rendering rate, 800x800 (paper's Figures 11, 12)",
            "tets/s (median)",
        ),
    ] {
        let mut by: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
        let mut refs: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
        for c in ok(kind).filter(|c| {
            c.unit == unit && !c.param_str("view").is_some_and(|v| v.starts_with("wall"))
        }) {
            let (Some(d), Some(p)) = (c.param_str("data"), c.param_f64("ranks")) else {
                continue;
            };
            by.entry(format!("Tessera {d}"))
                .or_default()
                .push((p, c.median));
            if let Some(r) = &c.reference {
                refs.entry(format!("ParaView {d}"))
                    .or_default()
                    .push((p, r.value));
            }
        }
        let lines: Vec<Series> = by.into_iter().collect();
        let marks: Vec<Series> = refs.into_iter().collect();
        draw(
            &dir.join(file),
            title,
            ("MPI ranks", ylabel),
            false,
            &lines,
            &marks,
        )?;
    }
    composite_plot(cases, dir)
}

/// Composite time per strategy against rank count for the largest dense tile, the
/// memory-bandwidth bound as crosses.
fn composite_plot(cases: &[Case], dir: &Path) -> Result<()> {
    let dense: Vec<&Case> = cases
        .iter()
        .filter(|c| c.kind == "composite" && c.unit == "s" && c.error.is_none())
        .filter(|c| c.param_f64("share") == Some(1.0))
        .collect();
    let pixels = |c: &Case| {
        c.param_str("size")
            .and_then(|s| s.split_once('x'))
            .and_then(|(w, h)| Some(w.parse::<u64>().ok()? * h.parse::<u64>().ok()?))
            .unwrap_or(0)
    };
    let Some(size) = dense
        .iter()
        .max_by_key(|c| pixels(c))
        .and_then(|c| c.param_str("size"))
    else {
        return Ok(());
    };
    let mut by: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    let mut bound: Vec<(f64, f64)> = Vec::new();
    for c in dense.iter().filter(|c| c.param_str("size") == Some(size)) {
        let (Some(s), Some(p)) = (c.param_str("strategy"), c.param_f64("ranks")) else {
            continue;
        };
        by.entry(s.to_string()).or_default().push((p, c.median));
        if let Some(r) = &c.reference {
            if !bound.iter().any(|b| b.0 == p) {
                bound.push((p, r.value));
            }
        }
    }
    let lines: Vec<Series> = by.into_iter().collect();
    draw(
        &dir.join("composite.png"),
        &format!("Compositing one dense {size} tile, over mode, RGBA32F"),
        ("MPI ranks", "seconds per frame (median)"),
        false,
        &lines,
        &[("memory-bandwidth bound".to_string(), bound)],
    )
}
