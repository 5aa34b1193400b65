//! `fluid-morph plot DIR`: line plots of `DIR/metrics.csv` as PNG (with `plotters`).
//! Text uses the bundled DejaVu Sans (`assets/fonts/`, Bitstream Vera licence), so no
//! system font is needed.

use super::files::PreviewError;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The font, compiled in.
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The columns plotted against `time`, with their axis labels; a column that is absent
/// (no morph columns in a plain scene) or empty is left out.
pub const PLOTTED: [(&str, &str); 5] = [
    ("density_error_avg_percent", "density error (avg, %)"),
    ("kinetic_energy", "kinetic energy (J)"),
    ("fill_ratio", "fill ratio of the target"),
    ("leaked", "leaked particles"),
    ("chamfer", "Chamfer distance (m)"),
];

/// A column of metrics.csv as `(time, value)` points (rows with an empty cell skipped).
pub type Series = Vec<(f64, f64)>;

/// Reads `path` (a metrics.csv) and returns each column of [`PLOTTED`] that has values.
pub fn read_series(path: &Path) -> Result<Vec<(&'static str, &'static str, Series)>, PreviewError> {
    let text = std::fs::read_to_string(path).map_err(|source| PreviewError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |line: usize, m: String| PreviewError::Invalid {
        path: path.to_path_buf(),
        message: format!("line {line}: {m}"),
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| bad(1, "empty file".into()))?
        .split(',')
        .collect();
    let time = header
        .iter()
        .position(|h| *h == "time")
        .ok_or_else(|| bad(1, "no `time` column".into()))?;
    let cols: Vec<(usize, &str, &str)> = PLOTTED
        .iter()
        .filter_map(|(name, label)| {
            header
                .iter()
                .position(|h| h == name)
                .map(|i| (i, *name, *label))
        })
        .collect();
    let mut series: Vec<Series> = vec![Vec::new(); cols.len()];
    for (k, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return Err(bad(
                k + 2,
                format!("{} cells, the header has {}", cells.len(), header.len()),
            ));
        }
        let num = |i: usize| -> Result<Option<f64>, PreviewError> {
            let c = cells[i].trim();
            if c.is_empty() {
                return Ok(None);
            }
            match c.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(bad(
                    k + 2,
                    format!("`{}` = `{c}` is not a finite number", header[i]),
                )),
            }
        };
        let Some(t) = num(time)? else {
            return Err(bad(k + 2, "`time` is empty".into()));
        };
        for (s, (i, _, _)) in series.iter_mut().zip(&cols) {
            if let Some(v) = num(*i)? {
                s.push((t, v));
            }
        }
    }
    Ok(cols
        .into_iter()
        .zip(series)
        .filter(|(_, s)| !s.is_empty())
        .map(|((_, n, l), s)| (n, l, s))
        .collect())
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bundled font is valid, so registration cannot fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The value axis of a series: its range padded by 5 %; a flat series (a count that stays
/// 0, say) gets `[0, 1]` at 0 and 10 % either side otherwise, so its labels differ (a pad of
/// a rounding error labelled every tick "0.0").
fn y_range(s: &Series) -> (f64, f64) {
    let (lo, hi) = s
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    if hi - lo > 1e-9 * hi.abs().max(lo.abs()).max(1e-30) {
        let pad = (hi - lo) * 0.05;
        (lo - pad, hi + pad)
    } else if hi == 0.0 {
        (0.0, 1.0)
    } else {
        let pad = 0.1 * hi.abs();
        (hi - pad, hi + pad)
    }
}

/// Draws one series as an RGB image of `width x height` pixels.
pub fn plot_rgb(label: &str, s: &Series, width: u32, height: u32) -> Result<Vec<u8>, String> {
    register_font();
    let mut buf = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (t0, t1) = (s[0].0, s[s.len() - 1].0.max(s[0].0 + 1e-9));
        let (lo, hi) = y_range(s);
        let mut chart = ChartBuilder::on(&root)
            .caption(label, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(s.iter().copied(), BLUE.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(buf)
}

/// Writes `DIR/plots/<column>.png` for every plotted column of `DIR/metrics.csv`; returns
/// the files.
pub fn plot_run(dir: &Path) -> Result<Vec<PathBuf>, PreviewError> {
    let csv = dir.join("metrics.csv");
    let series = read_series(&csv)?;
    if series.is_empty() {
        return Err(PreviewError::Invalid {
            path: csv,
            message: "no plottable column has values".into(),
        });
    }
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).map_err(|source| PreviewError::Io {
        path: out.clone(),
        source,
    })?;
    let mut written = Vec::new();
    for (name, label, s) in series {
        let (w, h) = (800, 400);
        let path = out.join(format!("{name}.png"));
        let rgb = plot_rgb(label, &s, w, h).map_err(|message| PreviewError::Invalid {
            path: path.clone(),
            message,
        })?;
        super::files::write_atomic(&path, &super::files::rgb_png_bytes(w, h, &rgb))?;
        written.push(path);
    }
    Ok(written)
}

/// One curve of a trade-off plot: measured `(cost, error)` points of one solver.
#[derive(Debug, Clone, PartialEq)]
pub struct TradeoffSeries {
    /// Legend entry (the solver).
    pub name: String,
    /// Colour `(r, g, b)`.
    pub colour: (u8, u8, u8),
    /// `(cost, error)` points; both must be positive (the axes are logarithmic).
    pub points: Vec<(f64, f64)>,
}

/// One panel of a trade-off plot.
#[derive(Debug, Clone, PartialEq)]
pub struct TradeoffPanel {
    /// Title.
    pub title: String,
    /// Label of the cost (x) axis.
    pub cost_label: String,
    /// Label of the error (y) axis.
    pub error_label: String,
    /// One entry per solver.
    pub series: Vec<TradeoffSeries>,
    /// Named points (e.g. the `quality` presets), drawn as rings with their names beside
    /// them so a reader can pick a setting from the plot; `(name, cost, error)`.
    pub labels: Vec<(String, f64, f64)>,
}

/// The Pareto front of `(cost, error)` points: those that no other point beats in both,
/// sorted by cost. Non-finite or non-positive points are left out.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(c, e)| c.is_finite() && e.is_finite() && *c > 0.0 && *e > 0.0)
        .collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for q in p {
        if front.last().is_none_or(|l| q.1 < l.1) {
            front.push(q);
        }
    }
    front
}

/// The range of a logarithmic axis over positive `values`: from their least to their
/// largest, widened by a factor 1.5 each way.
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    (lo / 1.5)..(hi * 1.5)
}

/// Draws `panels` side by side on a white `width x height` RGB image, one area each, with
/// `draw(panel, area)`.
fn draw_side_by_side<P>(
    panels: &[P],
    width: u32,
    height: u32,
    mut draw: impl FnMut(
        &P,
        &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    ) -> Result<(), String>,
) -> Result<Vec<u8>, String> {
    register_font();
    let mut buf = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (panel, area) in panels.iter().zip(areas) {
            draw(panel, &area)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(buf)
}

/// Draws trade-off panels side by side (log-log: cost across, error up; every point as a
/// dot, each series' Pareto front as a line) as an RGB image of `width x height` pixels.
pub fn tradeoff_rgb(panels: &[TradeoffPanel], width: u32, height: u32) -> Result<Vec<u8>, String> {
    draw_side_by_side(panels, width, height, |panel, area| {
        let all: Vec<(f64, f64)> = panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|(c, e)| c.is_finite() && e.is_finite() && *c > 0.0 && *e > 0.0)
            .collect();
        if all.is_empty() {
            return Ok(());
        }
        let range = |f: fn(&(f64, f64)) -> f64| log_range(all.iter().map(f));
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(range(|p| p.0).log_scale(), range(|p| p.1).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(panel.cost_label.as_str())
            .y_desc(panel.error_label.as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        for s in &panel.series {
            let c = RGBColor(s.colour.0, s.colour.1, s.colour.2);
            let front = pareto_front(&s.points);
            chart
                .draw_series(LineSeries::new(front, c.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(s.name.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2)));
            chart
                .draw_series(
                    s.points
                        .iter()
                        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
                        .map(|p| Circle::new(*p, 4, c.filled())),
                )
                .map_err(|e| e.to_string())?;
        }
        let positive = |x: f64, y: f64| x.is_finite() && y.is_finite() && x > 0.0 && y > 0.0;
        for (name, x, y) in panel.labels.iter().filter(|l| positive(l.1, l.2)) {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (*x, *y),
                    7,
                    BLACK.stroke_width(2),
                )))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((*x, *y))
                        + Text::new(name.clone(), (9, -16), ("sans-serif", 13).into_font()),
                ))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

/// Writes [`tradeoff_rgb`] as a PNG at `path` (atomically), `400 px` wide per panel.
pub fn write_tradeoff_png(path: &Path, panels: &[TradeoffPanel]) -> Result<(), PreviewError> {
    let (w, h) = (400 * panels.len().max(1) as u32, 380);
    write_drawn(path, w, h, tradeoff_rgb(panels, w, h))
}

/// Writes a drawn `w x h` RGB image as a PNG at `path` (atomically), or the drawing's
/// error as one naming `path`.
fn write_drawn(
    path: &Path,
    w: u32,
    h: u32,
    rgb: Result<Vec<u8>, String>,
) -> Result<(), PreviewError> {
    let rgb = rgb.map_err(|message| PreviewError::Invalid {
        path: path.to_path_buf(),
        message,
    })?;
    super::files::write_atomic(path, &super::files::rgb_png_bytes(w, h, &rgb))
}

/// One panel of a labelled scatter plot: named points, log-log.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterPanel {
    /// Title.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// `(name, x, y)`; both must be positive (the axes are logarithmic), others are left
    /// out.
    pub points: Vec<(String, f64, f64)>,
}

/// Draws scatter panels side by side (log-log, each point a dot with its name beside it)
/// as an RGB image of `width x height` pixels.
pub fn scatter_rgb(panels: &[ScatterPanel], width: u32, height: u32) -> Result<Vec<u8>, String> {
    draw_side_by_side(panels, width, height, |panel, area| {
        let points: Vec<&(String, f64, f64)> = panel
            .points
            .iter()
            .filter(|(_, x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
            .collect();
        if points.is_empty() {
            return Ok(());
        }
        let range = |f: fn(&(String, f64, f64)) -> f64| log_range(points.iter().map(|p| f(p)));
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(range(|p| p.1).log_scale(), range(|p| p.2).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_labels(6)
            .y_labels(6)
            .light_line_style(WHITE)
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        let c = RGBColor(31, 119, 180);
        chart
            .draw_series(points.iter().map(|p| {
                EmptyElement::at((p.1, p.2))
                    + Circle::new((0, 0), 4, c.filled())
                    + Text::new(p.0.clone(), (6, -6), ("sans-serif", 11))
            }))
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

/// Writes [`scatter_rgb`] as a PNG at `path` (atomically), `420 px` wide per panel.
pub fn write_scatter_png(path: &Path, panels: &[ScatterPanel]) -> Result<(), PreviewError> {
    let (w, h) = (420 * panels.len().max(1) as u32, 400);
    write_drawn(path, w, h, scatter_rgb(panels, w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scatter_plot_draws_its_points() {
        let panel = ScatterPanel {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            points: vec![
                ("a".into(), 1.0, 2.0),
                ("b".into(), 10.0, 0.5),
                ("bad".into(), -1.0, 1.0),
            ],
        };
        let rgb = scatter_rgb(&[panel.clone(), panel], 600, 300).unwrap();
        // Something besides the white background was drawn in both panels.
        let dark = |half: std::ops::Range<usize>| {
            rgb.chunks(3)
                .enumerate()
                .filter(|(k, px)| half.contains(&(k % 600)) && px.iter().any(|&c| c < 128))
                .count()
        };
        assert!(dark(0..300) > 100 && dark(300..600) > 100);
    }

    #[test]
    fn a_plot_draws_its_line_and_bad_cells_name_the_line() {
        let dir = std::env::temp_dir().join(format!("fm_plot_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("metrics.csv");
        std::fs::write(
            &csv,
            "time,density_error_avg_percent,fill_ratio\n0.1,0.5,\n0.2,0.4,0.3\n0.3,0.2,0.9\n",
        )
        .unwrap();
        let s = read_series(&csv).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(
            s[1].2,
            vec![(0.2, 0.3), (0.3, 0.9)],
            "empty cells are skipped"
        );
        let rgb = plot_rgb(s[0].1, &s[0].2, 400, 200).unwrap();
        let blue = rgb
            .chunks_exact(3)
            .filter(|p| p[2] > 200 && p[0] < 60 && p[1] < 60)
            .count();
        assert!(blue > 100, "{blue} line pixels");
        let files = plot_run(&dir).unwrap();
        assert_eq!(files.len(), 2);
        assert!(std::fs::read(&files[0]).unwrap().starts_with(b"\x89PNG"));
        std::fs::write(&csv, "time,fill_ratio\n0.1,abc\n").unwrap();
        let e = read_series(&csv).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("fill_ratio"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
    #[test]
    fn a_flat_series_gets_a_readable_axis() {
        let flat = |v: f64| -> Series { vec![(0.0, v), (1.0, v), (2.0, v)] };
        assert_eq!(y_range(&flat(0.0)), (0.0, 1.0));
        let (lo, hi) = y_range(&flat(5.0));
        assert!((lo - 4.5).abs() < 1e-12 && (hi - 5.5).abs() < 1e-12);
        let (lo, hi) = y_range(&vec![(0.0, 1.0), (1.0, 3.0)]);
        assert!((lo - 0.9).abs() < 1e-12 && (hi - 3.1).abs() < 1e-12);
    }

    #[test]
    fn pareto_front_keeps_only_undominated_points() {
        let p = [
            (1.0, 5.0),
            (2.0, 3.0),
            (2.5, 4.0),
            (3.0, 1.0),
            (4.0, 1.0),
            (0.5, f64::NAN),
        ];
        assert_eq!(pareto_front(&p), vec![(1.0, 5.0), (2.0, 3.0), (3.0, 1.0)]);
        let panel = TradeoffPanel {
            title: "t".into(),
            cost_label: "cost".into(),
            error_label: "error".into(),
            series: vec![TradeoffSeries {
                name: "DFSPH".into(),
                colour: (200, 0, 0),
                points: p.to_vec(),
            }],
            labels: Vec::new(),
        };
        let rgb = tradeoff_rgb(std::slice::from_ref(&panel), 400, 300).unwrap();
        let red = rgb
            .chunks_exact(3)
            .filter(|q| q[0] > 180 && q[1] < 40 && q[2] < 40)
            .count();
        assert!(red > 100, "{red} red pixels");
        // A named point adds its ring and name in black.
        let dark = |rgb: &[u8]| {
            rgb.chunks_exact(3)
                .filter(|q| q[0] < 60 && q[1] < 60 && q[2] < 60)
                .count()
        };
        let named = TradeoffPanel {
            labels: vec![("Balanced".into(), 2.0, 3.0)],
            ..panel
        };
        let with = tradeoff_rgb(&[named], 400, 300).unwrap();
        assert!(
            dark(&with) > dark(&rgb) + 50,
            "{} against {} dark pixels",
            dark(&with),
            dark(&rgb)
        );
    }
}
