//! The suite's plots, drawn from its cases with plotters: Table 1 in the manner of the paper's
//! Figure 9, partition time (Figure 10) and rendering rate (Figures 11 and 12), the last two
//! with ParaView's quoted figures and ParaView measured in the same run beside Tessera's.

use crate::bench::Case;
use crate::bench_partition::paper_table;
use anyhow::{anyhow, Context, Result};
use plotters::coord::CoordTranslate;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::BTreeMap;
use std::path::Path;

const FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
/// The whole image; its right `LEGEND_W` pixels hold the legend, clear of the data.
const SIZE: (u32, u32) = (1280, 640);
const LEGEND_W: u32 = 330;
/// Ten distinct series colours, reused in turn beyond ten.
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];
/// The colour index of a bound, drawn in black.
const BOUND: usize = usize::MAX;

/// The colour of index `i`.
fn colour(i: usize) -> RGBColor {
    if i == BOUND {
        BLACK
    } else {
        COLORS[i % COLORS.len()]
    }
}
/// The legend name of ParaView measured side by side in the same run.
const PV_MEASURED: &str = "ParaView 5.11 measured";
/// The legend name of ParaView's figures quoted in the issues.
const PV_QUOTED: &str = "ParaView 5.11 quoted";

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

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// Tessera's (or the paper's) curve: a solid line through filled dots.
    Line,
    /// ParaView measured in the same run: a dashed line through triangles.
    Measured,
    /// A quoted figure or a bound: crosses, unjoined.
    Quoted,
}

/// A named series of (x, y) points, drawn as `mark` in colour `colour(colour)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    pub mark: Mark,
    pub colour: usize,
    pub pts: Vec<(f64, f64)>,
}

impl Series {
    fn new(name: impl Into<String>, mark: Mark, colour: usize, pts: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            mark,
            colour,
            pts,
        }
    }
}

/// A point fit for log axes.
fn plottable(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite() && p.0 > 0.0 && p.1 > 0.0
}

/// The line of a series (none for crosses).
fn draw_path<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    pts: &[CT::From],
    mark: Mark,
    c: RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    CT::From: Clone,
{
    match mark {
        Mark::Line => area.draw(&PathElement::new(pts.to_vec(), c.stroke_width(2))),
        Mark::Measured => area.draw(&DashedPathElement::new(
            pts.iter().cloned(),
            8,
            5,
            c.stroke_width(2),
        )),
        Mark::Quoted => Ok(()),
    }
}

/// The marker of a series at `p`.
fn draw_glyph<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    p: CT::From,
    mark: Mark,
    c: RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    match mark {
        Mark::Line => area.draw(&Circle::new(p, 4, c.filled())),
        Mark::Measured => area.draw(&TriangleMarker::new(p, 7, c.stroke_width(2))),
        Mark::Quoted => area.draw(&Cross::new(p, 7, c.stroke_width(3))),
    }
}

/// Draw `series` on log-log (or lin-log) axes, the legend to the right of the chart.
fn draw(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    log_x: bool,
    series: &[Series],
) -> Result<()> {
    register_font()?;
    let all = series.iter().flat_map(|s| s.pts.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in all.filter(|p| plottable(p)) {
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
    // Down to just below a power of ten, so that the lowest points sit above a labelled decade.
    let (y0, y1) = (0.99 * 10f64.powf((y0 / 1.5).log10().floor()), y1 * 1.5);
    // A linear axis of rank counts: about one label per integer, so they fall on whole ranks.
    let x_labels = if log_x {
        10
    } else {
        ((x1 - x0).floor() as usize).clamp(2, 12)
    };
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow!("{}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (left, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let mut b = ChartBuilder::on(&left);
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
                .x_labels(x_labels)
                .light_line_style(WHITE)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .draw()
                .map_err(|e| err(&e))?;
            let area = chart.plotting_area();
            for s in series {
                let c = colour(s.colour);
                let pts: Vec<(f64, f64)> = s.pts.iter().copied().filter(plottable).collect();
                draw_path(area, &pts, s.mark, c).map_err(|e| err(&e))?;
                for &p in &pts {
                    draw_glyph(area, p, s.mark, c).map_err(|e| err(&e))?;
                }
            }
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
    draw_legend(&legend, series).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// One row per series, as many as fit, in the area right of the chart.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    series: &[Series],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    const ROW: i32 = 24;
    let font = ("sans-serif", 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let rows = (area.dim_in_pixel().1 as i32 - 2 * ROW) / ROW;
    for (i, s) in series.iter().take(rows.max(0) as usize).enumerate() {
        let y = 2 * ROW + ROW * i as i32;
        let c = colour(s.colour);
        draw_path(area, &[(6, y), (46, y)], s.mark, c)?;
        draw_glyph(area, (26, y), s.mark, c)?;
        area.draw_text(&s.name, &font, (56, y))?;
    }
    Ok(())
}

/// (regions → tets) to Figure 9's point: (tets at 1 region, tets added per kd-tree level).
fn growth_point(row: &BTreeMap<usize, f64>) -> Option<(f64, f64)> {
    let (&r0, &t0) = row.iter().next()?;
    let (&r1, &t1) = row.iter().next_back()?;
    let levels = (r1 as f64 / r0 as f64).log2();
    (levels > 0.0 && t1 > t0).then(|| (t0, (t1 - t0) / levels))
}

/// Whether an `also` figure is ParaView measured side by side in the same run.
fn measured_paraview(source: &str) -> bool {
    source.contains("ParaView") && source.contains("measured")
}

/// The series of a per-rank plot of `kind`'s cases in `unit`, per data set in one colour:
/// Tessera's medians (a line), the quoted reference (crosses) and ParaView measured in the
/// same run (the `also` figures, a dashed line), each against the rank count. ParaView's own
/// cases and the display wall's are left out (the wall's ParaView figure is not one wall).
pub fn rank_series(cases: &[Case], kind: &str, unit: &str) -> Vec<Series> {
    #[derive(Default)]
    struct Sets {
        tessera: Vec<(f64, f64)>,
        quoted: Vec<(f64, f64)>,
        measured: Vec<(f64, f64)>,
    }
    let mut by: BTreeMap<&str, Sets> = BTreeMap::new();
    let cases = cases.iter().filter(|c| {
        c.kind == kind
            && c.unit == unit
            && c.error.is_none()
            && c.param_str("backend") != Some("paraview")
            && !c.param_str("view").is_some_and(|v| v.starts_with("wall"))
    });
    for c in cases {
        let (Some(d), Some(p)) = (c.param_str("data"), c.param_f64("ranks")) else {
            continue;
        };
        let sets = by.entry(d).or_default();
        sets.tessera.push((p, c.median));
        if let Some(r) = &c.reference {
            sets.quoted.push((p, r.value));
        }
        if let Some(r) = c.also.iter().find(|r| measured_paraview(&r.source)) {
            sets.measured.push((p, r.value));
        }
    }
    let mut out = Vec::new();
    for (i, (d, sets)) in by.into_iter().enumerate() {
        for (name, mark, mut pts) in [
            (format!("Tessera {d}"), Mark::Line, sets.tessera),
            (format!("{PV_QUOTED}, {d}"), Mark::Quoted, sets.quoted),
            (format!("{PV_MEASURED}, {d}"), Mark::Measured, sets.measured),
        ] {
            pts.retain(plottable);
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            if !pts.is_empty() {
                out.push(Series::new(name, mark, i, pts));
            }
        }
    }
    out
}

/// Every plot of the suite into `dir`.
pub fn draw_all(root: &Path, cases: &[Case], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    table1_plot(root, cases, dir)?;
    rank_plots(cases, dir)?;
    composite_plot(cases, dir)
}

/// Figure 9: tets added per level against data size, the paper's and Tessera's per cut rule.
fn table1_plot(root: &Path, cases: &[Case], dir: &Path) -> Result<()> {
    let mut ours: BTreeMap<String, BTreeMap<String, BTreeMap<usize, f64>>> = BTreeMap::new();
    let ok = cases
        .iter()
        .filter(|c| c.kind == "table1" && c.error.is_none() && c.median.is_finite());
    for c in ok {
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
    let growth = |rows: &BTreeMap<String, BTreeMap<usize, f64>>| {
        let mut p: Vec<(f64, f64)> = rows.values().filter_map(growth_point).collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        p
    };
    let mut series = vec![Series::new(
        "paper (ParaView, median cut)",
        Mark::Line,
        0,
        growth(&paper_table(root)?),
    )];
    for (i, (cut, rows)) in ours.iter().enumerate() {
        series.push(Series::new(
            format!("Tessera, cut {cut}"),
            Mark::Line,
            i + 1,
            growth(rows),
        ));
    }
    draw(
        &dir.join("table1.png"),
        "Tets added per kd-tree level against data size (paper's Figure 9)",
        (
            "tets in the data set",
            "tets added per level (1 to max regions)",
        ),
        true,
        &series,
    )
}

/// Partition time and rendering rate against rank count, ParaView beside Tessera.
fn rank_plots(cases: &[Case], dir: &Path) -> Result<()> {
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
        let series = rank_series(cases, kind, unit);
        draw(
            &dir.join(file),
            title,
            ("MPI ranks", ylabel),
            false,
            &series,
        )?;
    }
    Ok(())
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
    let mut series: Vec<Series> = by
        .into_iter()
        .enumerate()
        .map(|(i, (s, pts))| Series::new(s, Mark::Line, i, pts))
        .collect();
    series.push(Series::new(
        "memory-bandwidth bound",
        Mark::Quoted,
        BOUND,
        bound,
    ));
    draw(
        &dir.join("composite.png"),
        &format!("Compositing one dense {size} tile, over mode, RGBA32F"),
        ("MPI ranks", "seconds per frame (median)"),
        false,
        &series,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::SuiteResult;

    /// A small results file: render tets/s for two data sets on 1 and 2 ranks, one with quoted
    /// and measured ParaView figures, beside cases the plot must leave out.
    const RESULTS: &str = r#"{
      "schema": "tessera.bench/1", "suite": "only-render", "quick": false,
      "machine": {"cores": 2, "memory_gib": 4.0, "cpu": "test"}, "started_unix": 0,
      "cases": [
        {"name": "render a P=2 tets/s", "unit": "tets/s", "runs": [], "median": 3.0e6,
         "min": 0, "max": 0, "kind": "render",
         "params": {"data": "a", "ranks": 2, "view": "800x800"},
         "reference": {"value": 7.0e5, "source": "ParaView 5.11 (issue 5)"},
         "also": [{"value": 5.5e5, "source": "ParaView measured in this run"}]},
        {"name": "render a P=1 tets/s", "unit": "tets/s", "runs": [], "median": 2.0e6,
         "min": 0, "max": 0, "kind": "render",
         "params": {"data": "a", "ranks": 1, "view": "800x800"},
         "also": [{"value": 9.0, "source": "a bound"},
                  {"value": 4.5e5, "source": "ParaView measured in this run"}]},
        {"name": "render b P=1 tets/s", "unit": "tets/s", "runs": [], "median": 1.0e6,
         "min": 0, "max": 0, "kind": "render",
         "params": {"data": "b", "ranks": 1, "view": "800x800"}},
        {"name": "render a P=1 frame", "unit": "s", "runs": [], "median": 0.5,
         "min": 0, "max": 0, "kind": "render", "params": {"data": "a", "ranks": 1},
         "also": [{"value": 2.0, "source": "ParaView measured in this run"}]},
        {"name": "render a P=1 ParaView frame", "unit": "tets/s", "runs": [], "median": 4.0e5,
         "min": 0, "max": 0, "kind": "render",
         "params": {"data": "a", "ranks": 1, "backend": "paraview"}},
        {"name": "render a wall P=4 tets/s", "unit": "tets/s", "runs": [], "median": 3.0e5,
         "min": 0, "max": 0, "kind": "render",
         "params": {"data": "a", "ranks": 4, "view": "wall 2x2 960x540"},
         "also": [{"value": 8.0e4, "source": "ParaView measured in this run, whole wall"}]},
        {"name": "render b P=2 tets/s", "unit": "tets/s", "runs": [], "median": 0,
         "min": 0, "max": 0, "kind": "render", "params": {"data": "b", "ranks": 2},
         "error": "mpirun failed"},
        {"name": "partition a P=4", "unit": "s", "runs": [], "median": 0.25,
         "min": 0, "max": 0, "kind": "partition_time", "params": {"data": "a", "ranks": 4},
         "reference": {"value": 2.5, "source": "ParaView 5.11 RedistributeDataSet (issue 4)"},
         "also": [{"value": 15.5,
                   "source": "ParaView RedistributeDataSet measured in this run"}]}
      ]
    }"#;

    fn cases() -> Vec<Case> {
        serde_json::from_str::<SuiteResult>(RESULTS)
            .expect("the test's results file parses")
            .cases
    }

    #[test]
    fn rank_series_draws_measured_paraview_beside_quoted() {
        let render = rank_series(&cases(), "render", "tets/s");
        let expect = vec![
            Series::new("Tessera a", Mark::Line, 0, vec![(1.0, 2.0e6), (2.0, 3.0e6)]),
            Series::new(
                "ParaView 5.11 quoted, a",
                Mark::Quoted,
                0,
                vec![(2.0, 7.0e5)],
            ),
            Series::new(
                "ParaView 5.11 measured, a",
                Mark::Measured,
                0,
                vec![(1.0, 4.5e5), (2.0, 5.5e5)],
            ),
            Series::new("Tessera b", Mark::Line, 1, vec![(1.0, 1.0e6)]),
        ];
        assert_eq!(render, expect);
        let partition = rank_series(&cases(), "partition_time", "s");
        let expect = vec![
            Series::new("Tessera a", Mark::Line, 0, vec![(4.0, 0.25)]),
            Series::new("ParaView 5.11 quoted, a", Mark::Quoted, 0, vec![(4.0, 2.5)]),
            Series::new(
                "ParaView 5.11 measured, a",
                Mark::Measured,
                0,
                vec![(4.0, 15.5)],
            ),
        ];
        assert_eq!(partition, expect);
        assert!(rank_series(&cases(), "render", "frames/s").is_empty());
    }

    #[test]
    fn rank_plots_write_both_pngs() {
        let dir = std::env::temp_dir().join(format!("tessera-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        rank_plots(&cases(), &dir).expect("plots drawn");
        for f in ["partition_time.png", "render_rate.png"] {
            let bytes = std::fs::read(dir.join(f)).expect("plot written");
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f} is a PNG");
        }
        std::fs::remove_dir_all(&dir).expect("temp dir removed");
    }
}
