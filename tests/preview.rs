//! Pictures without a GPU: `fluid-morph run --preview`, `render` and `plot` on a small
//! morph, checked by decoding what they wrote; and the errors of bad run folders.

#![cfg(feature = "pictures")]

use bevy_fluid_morph::preview::BACKGROUND;
use bevy_fluid_morph::preview::files::{RenderOptions, read_run_info, render_run};
use std::path::{Path, PathBuf};
use std::process::Command;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fm_preview_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A ball becoming a box: about 500 fluid particles, 0.6 s, 10 frames per second.
const SCENE: &str = r#"(
    name: "preview test",
    fluid: (spacing: 0.016, shapes: [(shape: (kind: Sphere(radius: 0.08), translation: (0.15, 0.2, 0.2)))]),
    container: (min: (0.0, 0.0, 0.0), max: (0.6, 0.4, 0.4)),
    gravity: (0.0, 0.0, 0.0),
    control: (
        preset: FengLiu2018,
        spacing: 0.03,
        source: (kind: Sphere(radius: 0.08), translation: (0.15, 0.2, 0.2)),
        targets: [(kind: Box(half_extents: (0.06, 0.06, 0.06)), translation: (0.42, 0.2, 0.2))],
    ),
    time: (duration: 0.6, frame_rate: 10.0),
)"#;

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn particle_pixels(rgb: &[u8]) -> usize {
    // Fluid is drawn blue to white; the container lines are grey.
    rgb.chunks_exact(3)
        .filter(|p| *p != BACKGROUND && p[2] > p[0] + 20)
        .count()
}

fn centroid_x(w: u32, rgb: &[u8]) -> f64 {
    let (mut s, mut n) = (0.0, 0.0);
    for (i, p) in rgb.chunks_exact(3).enumerate() {
        if *p != BACKGROUND && p[2] > p[0] + 20 {
            s += (i as u32 % w) as f64;
            n += 1.0;
        }
    }
    s / n
}

/// `fluid-morph run` of [`SCENE`] in a fresh folder `temp(name)` with `--quiet` and
/// `extra`; returns the folder and the run's output folder in it.
fn run_scene(name: &str, extra: &[&str]) -> (PathBuf, PathBuf) {
    let dir = temp(name);
    let scene = dir.join("scene.fluid.ron");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_fluid-morph"))
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (dir, out)
}

#[test]
fn run_with_preview_draws_the_fluid_moving_to_the_target() {
    let (dir, out) = run_scene("run", &["--preview"]);
    let info = read_run_info(&out).unwrap();
    assert_eq!(info.spacing, 0.016);
    // 7 frames (0..=6), each a PNG that shows particles.
    let first = decode(&out.join("png/frame_00000.png"));
    let last = decode(&out.join("png/frame_00006.png"));
    assert_eq!((first.0, first.1), (800, 450));
    let (a, b) = (particle_pixels(&first.2), particle_pixels(&last.2));
    assert!(a > 500 && b > 500, "particle pixels {a} / {b}");
    // The target is to the right (+x) of the source: the drawn fluid moves right.
    let (xa, xb) = (centroid_x(800, &first.2), centroid_x(800, &last.2));
    assert!(xb > xa + 20.0, "fluid centroid on screen {xa} -> {xb}");
    // Contact sheet: all 7 frames (of 8 asked) in 4 x 2 tiles of 400 x 225, each with
    // particles; the eighth tile stays empty.
    let (w, h, sheet) = decode(&out.join("contact_sheet.png"));
    assert_eq!((w, h), (1600, 450));
    for k in 0..8u32 {
        let (tx, ty) = (k % 4, k / 4);
        let mut tile = Vec::new();
        for y in ty * 225..(ty + 1) * 225 {
            let row = (y * 1600 + tx * 400) as usize * 3;
            tile.extend_from_slice(&sheet[row..row + 400 * 3]);
        }
        let n = particle_pixels(&tile);
        if k < 7 {
            assert!(n > 100, "tile {k}: {n} particle pixels");
        } else {
            assert_eq!(n, 0, "tile {k} has no frame");
        }
    }
    let gif = std::fs::read(out.join("morph.gif")).unwrap();
    assert!(gif.starts_with(b"GIF89a"));
    let frames = gif::DecodeOptions::new()
        .read_info(&gif[..])
        .unwrap()
        .into_iter()
        .count();
    assert_eq!(frames, 7);
    // Plots: one PNG per column with values, morph columns included.
    for name in [
        "density_error_avg_percent",
        "kinetic_energy",
        "fill_ratio",
        "leaked",
    ] {
        let (w, h, px) = decode(&out.join(format!("plots/{name}.png")));
        assert_eq!((w, h), (800, 400));
        let ink = px
            .chunks_exact(3)
            .filter(|p| p[2] > 200 && p[0] < 60)
            .count();
        assert!(ink > 200, "{name}: {ink} line pixels");
    }
    // Nothing half-written is left behind.
    let partial = walk(&out)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "partial"))
        .count();
    assert_eq!(partial, 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn walk(d: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(d).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            v.extend(walk(&p));
        } else {
            v.push(p);
        }
    }
    v
}

#[test]
fn bad_run_folders_name_the_file_and_field() {
    let dir = temp("bad");
    let o = RenderOptions::default();
    let e = render_run(&dir, &o).unwrap_err().to_string();
    assert!(e.contains("run.ron"), "{e}");
    std::fs::write(
        dir.join("run.ron"),
        "(scene: \"s\", spacing: -0.01, container: ((0, 0, 0), (1, 1, 1)), frame_rate: 10)",
    )
    .unwrap();
    let e = render_run(&dir, &o).unwrap_err().to_string();
    assert!(e.contains("run.ron") && e.contains("spacing"), "{e}");
    std::fs::write(dir.join("run.ron"), "(scene: \"s\", spacing: 0.01,").unwrap();
    let e = render_run(&dir, &o).unwrap_err().to_string();
    assert!(e.contains("run.ron"), "{e}");
    std::fs::write(
        dir.join("run.ron"),
        "(scene: \"s\", spacing: 0.01, container: ((0, 0, 0), (1, 1, 1)), frame_rate: 10)",
    )
    .unwrap();
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    let e = render_run(&dir, &o).unwrap_err().to_string();
    assert!(e.contains("no frame_"), "{e}");
    std::fs::write(dir.join("frames/frame_00000.ply"), b"ply\nformat ascii").unwrap();
    let e = render_run(&dir, &o).unwrap_err().to_string();
    assert!(e.contains("frame_00000.ply"), "{e}");
    assert!(
        !dir.join("png/frame_00000.png").exists(),
        "nothing half-written"
    );
    let e = render_run(
        &dir,
        &RenderOptions {
            width: 0,
            ..o.clone()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--width"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// With `--surface`, `render` draws the surface meshes as water: water-coloured pixels
/// where the fluid is, over a larger share of the frame than the particle discs of the
/// same run framed the old way (the camera now frames the fluid and the targets over the
/// run, not the container).
#[test]
fn render_draws_surfaces_as_water_framed_on_the_fluid() {
    let (dir, out) = run_scene("surface", &["--surface", "--preview"]);
    let (w, h, rgb) = decode(&out.join("png/frame_00006.png"));
    // Water: blue well above red and green (the shading keeps the hue; foam is whiter and
    // not counted).
    let water = rgb
        .chunks_exact(3)
        .filter(|p| p[2] as i32 > p[0] as i32 + 60 && p[2] > p[1])
        .count();
    let share = water as f64 / (w * h) as f64;
    // The fluid (a 0.12 m box at the end) in a 0.6 m container: a few percent of the frame
    // when the camera framed the container; framed on the run, several times that.
    assert!(
        share > 0.05,
        "water covers {:.1} % of the last frame",
        share * 100.0
    );
    // No surface: the same frame as discs (the run folder without `surface/`).
    std::fs::remove_dir_all(out.join("surface")).unwrap();
    let opts = RenderOptions::default();
    render_run(&out, &opts).unwrap();
    let (_, _, discs) = decode(&out.join("png/frame_00006.png"));
    let disc_water = discs
        .chunks_exact(3)
        .filter(|p| p[2] as i32 > p[0] as i32 + 60 && p[2] > p[1])
        .count();
    assert!(disc_water > 0);
    assert_ne!(rgb, discs, "the surface and the discs look the same");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A small dam break against `obstacles`.
fn dam_with(obstacles: &str) -> String {
    format!(
        r#"(
    name: "obstacles test",
    fluid: (spacing: 0.02, blocks: [(min: (0.0, 0.0, 0.0), max: (0.12, 0.2, 0.3))]),
    container: (min: (0.0, 0.0, 0.0), max: (0.6, 0.3, 0.3)),
    obstacles: [{obstacles}],
    time: (duration: 0.2, frame_rate: 10.0),
)"#
    )
}

/// A ball and a torus lying on the floor.
const OBSTACLES: &str = "Sphere(center: (0.3, 0.05, 0.08), radius: 0.05), \
    Shape(shape: (kind: Torus(major_radius: 0.06, minor_radius: 0.025), translation: (0.45, 0.025, 0.2)))";

/// Obstacles in the pictures and beside the frames: `run` writes their surfaces once,
/// `obstacles.{ply,obj}` (the ball's and the torus's volumes, to the tessellation's
/// 0.5 %), `render` draws them as matt warm-grey solids (red above blue, which neither the
/// blue-to-white fluid nor the grey container lines are), and without the file the same
/// frame has no such pixel (one change); a later run of a scene without obstacles into
/// the same folder removes them.
#[test]
fn runs_write_their_obstacles_and_render_draws_them() {
    let dir = temp("obstacles");
    let scene = dir.join("scene.fluid.ron");
    std::fs::write(&scene, dam_with(OBSTACLES)).unwrap();
    let out = dir.join("out");
    let run = |scene: &Path| {
        let o = Command::new(env!("CARGO_BIN_EXE_fluid-morph"))
            .args(["run", scene.to_str().unwrap(), "--out"])
            .arg(&out)
            .args(["--quiet", "--preview"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&scene);
    let bytes = std::fs::read(out.join("obstacles.ply")).unwrap();
    let (p, n, t) = bevy_fluid_morph::io::ply::read_mesh(&bytes).unwrap();
    let volume = bevy_fluid_morph::io::mesh::signed_volume(&p, &t);
    let pi = std::f64::consts::PI;
    let exact = 4.0 / 3.0 * pi * 0.05f64.powi(3) + 2.0 * pi * pi * 0.06 * 0.025f64.powi(2);
    assert!(
        (volume - exact).abs() < 5e-3 * exact,
        "obstacles.ply encloses {volume} m^3 against {exact}"
    );
    assert_eq!(n.len(), p.len());
    let obj = std::fs::read_to_string(out.join("obstacles.obj")).unwrap();
    assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), t.len());
    let stone = |rgb: &[u8]| {
        rgb.chunks_exact(3)
            .filter(|p| p[0] as i32 > p[2] as i32 + 5 && p[0] >= p[1])
            .count()
    };
    let (w, h, with) = decode(&out.join("png/frame_00002.png"));
    let share = stone(&with) as f64 / (w * h) as f64;
    assert!(
        share > 0.01,
        "obstacles cover {:.2} % of the frame",
        share * 100.0
    );
    std::fs::remove_file(out.join("obstacles.ply")).unwrap();
    render_run(&out, &RenderOptions::default()).unwrap();
    let (_, _, without) = decode(&out.join("png/frame_00002.png"));
    assert_eq!(stone(&without), 0, "obstacle pixels without obstacles.ply");
    // The same folder, a scene without obstacles: no stale obstacle files.
    std::fs::write(&scene, dam_with("")).unwrap();
    run(&scene);
    assert!(!out.join("obstacles.obj").exists());
    assert!(!out.join("obstacles.ply").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
