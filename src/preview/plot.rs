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

/// Draws one series as an RGB image of `width x height` pixels.
pub fn plot_rgb(label: &str, s: &Series, width: u32, height: u32) -> Result<Vec<u8>, String> {
    register_font();
    let mut buf = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (t0, t1) = (s[0].0, s[s.len() - 1].0.max(s[0].0 + 1e-9));
        let (lo, hi) = s
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        let pad = ((hi - lo) * 0.05).max(1e-12 + hi.abs() * 1e-3);
        let mut chart = ChartBuilder::on(&root)
            .caption(label, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
