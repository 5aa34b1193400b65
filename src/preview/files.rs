//! `fluid-morph render DIR`: the PLY frames of a run as PNG images, a contact sheet and an
//! animated GIF. Every file is written to a temporary name and renamed, so a failed render
//! leaves no half-written picture.

use super::{Camera, Colouring, Image, Layer, MeshLayer, MeshLook, RunInfo};
use crate::io::ply::MeshParts;
use glam::Vec3;
use std::path::{Path, PathBuf};

/// Why a render failed; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is not what the renderer reads.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field where there is one.
        message: String,
    },
    /// The run folder lacks `run.ron` or frames, or holds a bad one.
    #[error(transparent)]
    Folder(#[from] crate::run::RunFolderError),
    /// An option is out of range.
    #[error("{field}: {message}")]
    Option {
        /// The option.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
}

pub use super::options::RenderOptions;

/// What a render wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    /// PNG frames written (`DIR/png/frame_NNNNN.png`).
    pub frames: usize,
    /// The contact sheet.
    pub sheet: PathBuf,
    /// The animated GIF.
    pub gif: PathBuf,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PreviewError + '_ {
    move |source| PreviewError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub use crate::run::info::{read_run_info, write_run_info};

/// Writes `bytes` to `path` through [`crate::io::write_atomic`].
pub(super) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PreviewError> {
    crate::io::write_atomic(path, |w| std::io::Write::write_all(w, bytes)).map_err(io(path))
}

/// Encodes `img` as an 8-bit RGB PNG.
pub fn png_bytes(img: &Image) -> Vec<u8> {
    rgb_png_bytes(img.width, img.height, &img.rgb)
}

/// Encodes `width * height` RGB pixels (`rgb`, rows from the top) as an 8-bit PNG.
pub fn rgb_png_bytes(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // Writing to memory cannot fail for a well-sized buffer.
        let mut w = enc.write_header().expect("PNG header");
        w.write_image_data(rgb).expect("PNG data");
    }
    out
}

pub use crate::run::info::frame_files;

fn read_ply(path: &Path) -> Result<(Vec<Vec3>, Vec<Vec3>), PreviewError> {
    Ok(crate::run::info::read_frame(path)?)
}

/// The box the camera frames: the fluid and the source control particles (which end on
/// the targets) over the whole run, each frame's from its 0.2nd to its 99.8th percentile
/// on each axis (a lone splash does not widen the view), two spacings wider, inside the
/// container.
pub fn view_box(info: &RunInfo, frames: &[PathBuf]) -> Result<(Vec3, Vec3), PreviewError> {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    let mut take = |p: &[Vec3]| {
        let finite: Vec<Vec3> = p.iter().copied().filter(|x| x.is_finite()).collect();
        if finite.is_empty() {
            return;
        }
        for a in 0..3 {
            let mut c: Vec<f32> = finite.iter().map(|x| x[a]).collect();
            let n = c.len() - 1;
            let l = *c.select_nth_unstable_by(n * 2 / 1000, f32::total_cmp).1;
            let h = *c.select_nth_unstable_by(n - n * 2 / 1000, f32::total_cmp).1;
            lo[a] = lo[a].min(l);
            hi[a] = hi[a].max(h);
        }
    };
    for f in frames {
        take(&read_ply(f)?.0);
        if let Some(cp) = beside(f, "control") {
            take(&read_ply(&cp)?.0);
        }
    }
    let (clo, chi) = info.container;
    if !(lo.cmple(hi).all()) {
        return Ok((clo, chi));
    }
    let pad = Vec3::splat(2.0 * info.spacing);
    Ok(((lo - pad).max(clo), (hi + pad).min(chi)))
}

/// `DIR/<folder>/frame_NNNNN.ply` beside `DIR/frames/frame_NNNNN.ply` (`control`,
/// `surface`), where it exists.
fn beside(frame: &Path, folder: &str) -> Option<PathBuf> {
    let dir = frame.parent()?.parent()?;
    Some(dir.join(folder).join(frame.file_name()?)).filter(|f| f.exists())
}

/// Foam per surface vertex: the speed of the nearest particle within two spacings over
/// `max`, from 0 below half of it to 1 at it (white water where the fluid is fastest).
fn foam(vertices: &[Vec3], p: &[Vec3], v: &[Vec3], spacing: f32, max: f32) -> Vec<f32> {
    use std::collections::HashMap;
    let cell = |x: Vec3| (x / (2.0 * spacing)).floor().as_ivec3();
    let mut grid: HashMap<glam::IVec3, Vec<u32>> = HashMap::new();
    for (i, x) in p.iter().enumerate() {
        if x.is_finite() {
            grid.entry(cell(*x)).or_default().push(i as u32);
        }
    }
    vertices
        .iter()
        .map(|x| {
            let c = cell(*x);
            let mut best = (f32::INFINITY, 0.0f32);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        for &i in grid
                            .get(&(c + glam::IVec3::new(dx, dy, dz)))
                            .into_iter()
                            .flatten()
                        {
                            let d = p[i as usize].distance_squared(*x);
                            if d < best.0 {
                                best = (d, v[i as usize].length());
                            }
                        }
                    }
                }
            }
            ((best.1 / max.max(1e-6) - 0.5) * 2.0).clamp(0.0, 1.0)
        })
        .collect()
}

/// The speed (m/s) at and over which the surface is drawn white; foam starts at half of it
/// (or of the frame's 99th-percentile speed, where that is higher).
pub const FOAM_SPEED: f32 = 1.5;

/// Reads `DIR/obstacles.ply` where the run wrote one (a scene with obstacles).
pub fn read_obstacles(dir: &Path) -> Result<Option<MeshParts>, PreviewError> {
    let path = dir.join(crate::run::OBSTACLE_FILES[0]);
    if !path.exists() {
        return Ok(None);
    }
    let bytes = std::fs::read(&path).map_err(io(&path))?;
    crate::io::ply::read_mesh(&bytes)
        .map(Some)
        .map_err(|e| PreviewError::Invalid {
            path,
            message: e.to_string(),
        })
}

/// Renders one frame (and its control particles when asked and present), framing `view`
/// ([`view_box`]): the surface mesh from `DIR/surface/` where the run has one (lit water,
/// foam where the fluid is fast), else the particles as discs; the obstacles
/// ([`read_obstacles`]) as matt solids.
pub fn render_frame(
    info: &RunInfo,
    frame: &Path,
    view: (Vec3, Vec3),
    size: (u32, u32),
    control: bool,
    obstacles: Option<&MeshParts>,
) -> Result<Image, PreviewError> {
    let (width, height) = size;
    let (p, v) = read_ply(frame)?;
    let (lo, hi) = info.container;
    let cam = Camera::fitting(view.0, view.1, width as f32 / height as f32);
    let mut img = Image::new(width, height);
    // Colour scale: the frame's 99th speed percentile, so one fast splash does not wash
    // everything out (at least 0.05 m/s).
    let mut speeds: Vec<f32> = v
        .iter()
        .map(|u| u.length())
        .filter(|s| s.is_finite())
        .collect();
    let max = if speeds.is_empty() {
        1.0
    } else {
        let k = (speeds.len() - 1) * 99 / 100;
        *speeds.select_nth_unstable_by(k, f32::total_cmp).1
    };
    let max = max.max(0.05);
    match beside(frame, "surface") {
        Some(sf) => {
            let bytes = std::fs::read(&sf).map_err(io(&sf))?;
            let (mp, mn, mt) =
                crate::io::ply::read_mesh(&bytes).map_err(|e| PreviewError::Invalid {
                    path: sf.clone(),
                    message: e.to_string(),
                })?;
            // Foam only where the water is fast in absolute terms too (from 0.75 m/s).
            let f = foam(&mp, &p, &v, info.spacing, max.max(FOAM_SPEED));
            img.draw_mesh(
                &cam,
                &MeshLayer {
                    positions: &mp,
                    normals: &mn,
                    triangles: &mt,
                    foam: &f,
                    look: MeshLook::Water,
                },
            );
        }
        None => img.splat(
            &cam,
            &Layer {
                position: &p,
                velocity: &v,
                diameter: info.spacing,
                colouring: Colouring::Speed { max },
            },
        ),
    }
    if let Some((op, on, ot)) = obstacles {
        img.draw_mesh(
            &cam,
            &MeshLayer {
                positions: op,
                normals: on,
                triangles: ot,
                foam: &[],
                look: MeshLook::Solid(super::OBSTACLE),
            },
        );
    }
    if control && let Some(cp) = beside(frame, "control") {
        let (q, w) = read_ply(&cp)?;
        img.splat(
            &cam,
            &Layer {
                position: &q,
                velocity: &w,
                diameter: 0.6 * info.spacing,
                colouring: Colouring::Flat([245, 150, 40]),
            },
        );
    }
    img.draw_box(&cam, lo, hi);
    Ok(img)
}

/// Renders every frame of the run in `dir` to `DIR/png/`, then `DIR/contact_sheet.png`
/// and `DIR/morph.gif`.
pub fn render_run(dir: &Path, opts: &RenderOptions) -> Result<RenderSummary, PreviewError> {
    let check = |field: &'static str, v: u32, lo: u32, hi: u32| {
        if v < lo || v > hi {
            Err(PreviewError::Option {
                field,
                message: format!("must be in {lo}..={hi}, got {v}"),
            })
        } else {
            Ok(())
        }
    };
    check("--width", opts.width, 16, 8192)?;
    check("--height", opts.height, 16, 8192)?;
    check("--sheet-frames", opts.sheet_frames, 1, 64)?;
    check("--gif-width", opts.gif_width, 16, 2048)?;
    let info = read_run_info(dir)?;
    let frames = frame_files(dir)?;
    let png_dir = dir.join("png");
    std::fs::create_dir_all(&png_dir).map_err(io(&png_dir))?;
    let view = view_box(&info, &frames)?;
    let obstacles = read_obstacles(dir)?;
    let obstacles = obstacles.as_ref();
    for f in &frames {
        let img = render_frame(
            &info,
            f,
            view,
            (opts.width, opts.height),
            opts.control,
            obstacles,
        )?;
        let name = f.with_extension("png");
        let out = png_dir.join(name.file_name().unwrap_or_default());
        write_atomic(&out, &png_bytes(&img))?;
    }
    // Contact sheet: evenly spaced frames, first and last included, 4 across.
    let n = (opts.sheet_frames as usize).min(frames.len());
    let pick = |k: usize, n: usize| {
        if n == 1 {
            frames.len() - 1
        } else {
            k * (frames.len() - 1) / (n - 1)
        }
    };
    let cols = n.min(4) as u32;
    let rows = (n as u32).div_ceil(cols);
    let (tw, th) = (opts.width / 2, opts.height / 2);
    let mut sheet = Image::new(cols * tw, rows * th);
    for k in 0..n {
        let tile = render_frame(
            &info,
            &frames[pick(k, n)],
            view,
            (tw, th),
            opts.control,
            obstacles,
        )?;
        sheet.blit(&tile, (k as u32 % cols) * tw, (k as u32 / cols) * th);
    }
    let sheet_path = dir.join("contact_sheet.png");
    write_atomic(&sheet_path, &png_bytes(&sheet))?;
    // GIF: at most 60 frames, at the run's frame rate slowed to fit.
    let gw = opts.gif_width;
    let gh = ((gw as u64 * opts.height as u64) / opts.width as u64).max(16) as u32;
    let count = frames.len().min(60);
    let stride = frames.len().div_ceil(count);
    let delay = ((100.0 * stride as f32 / info.frame_rate.max(1.0)).round() as u16).max(2);
    let mut gif_bytes = Vec::new();
    {
        let gif_err = |e: gif::EncodingError| PreviewError::Invalid {
            path: dir.join("morph.gif"),
            message: e.to_string(),
        };
        let mut enc =
            gif::Encoder::new(&mut gif_bytes, gw as u16, gh as u16, &[]).map_err(gif_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        for f in frames.iter().step_by(stride) {
            let img = render_frame(&info, f, view, (gw, gh), opts.control, obstacles)?;
            let mut frame = gif::Frame::from_rgb_speed(gw as u16, gh as u16, &img.rgb, 10);
            frame.delay = delay;
            enc.write_frame(&frame).map_err(gif_err)?;
        }
    }
    let gif_path = dir.join("morph.gif");
    write_atomic(&gif_path, &gif_bytes)?;
    Ok(RenderSummary {
        frames: frames.len(),
        sheet: sheet_path,
        gif: gif_path,
    })
}
