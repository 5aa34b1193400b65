//! The viewer opens a window under Xvfb (Mesa's software Vulkan), runs a bundled scene
//! and writes a screenshot whose pixels show the particles. Skipped, with the reason
//! printed, where no X server or Vulkan driver can be had.

#![cfg(all(feature = "viewer", feature = "pictures"))]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn missing_display() -> Option<String> {
    let has = |cmd: &str| {
        Command::new("sh")
            .args(["-c", &format!("command -v {cmd}")])
            .stdout(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if !has("Xvfb") {
        return Some("no Xvfb (Debian: apt-get install xvfb xauth)".into());
    }
    let icd = ["/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d"]
        .iter()
        .any(|d| std::fs::read_dir(d).is_ok_and(|mut r| r.next().is_some()));
    if !icd {
        return Some(
            "no Vulkan driver (Debian: apt-get install mesa-vulkan-drivers libvulkan1)".into(),
        );
    }
    None
}

/// Runs the viewer on the quick morph for 20 frames under a fresh Xvfb with `extra`
/// arguments and returns its 640 x 360 screenshot as RGB, or `None` (the reason printed)
/// where no X server or Vulkan driver can be had.
fn screenshot(test: &str, extra: &[&str]) -> Option<(u32, u32, Vec<u8>)> {
    screenshot_of(test, "scenes/morph_quick.fluid.ron", extra)
}

/// [`screenshot`] of `scene`.
fn screenshot_of(test: &str, scene: &str, extra: &[&str]) -> Option<(u32, u32, Vec<u8>)> {
    if let Some(why) = missing_display() {
        eprintln!("SKIPPED {test}: {why}");
        return None;
    }
    // Xvfb picks a free display and writes its number to stdout (`-displayfd`): the tests
    // of this file run at the same time, each under its own server.
    let mut xvfb = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "1024x768x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("Xvfb starts");
    let mut number = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(xvfb.stdout.take().expect("Xvfb's stdout")),
        &mut number,
    )
    .expect("Xvfb names its display");
    let display = format!(":{}", number.trim());
    std::thread::sleep(Duration::from_millis(1500));
    let shot = std::env::temp_dir().join(format!("fm_{test}_{}.png", std::process::id()));
    let _ = std::fs::remove_file(&shot);
    let root = env!("CARGO_MANIFEST_DIR");
    let mut viewer = Command::new(env!("CARGO_BIN_EXE_fluid-morph-viewer"))
        .current_dir(root)
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .args([scene, "--size", "640x360", "--frames", "20"])
        .args(extra)
        .arg("--screenshot")
        .arg(&shot)
        .spawn()
        .expect("the viewer starts");
    let start = Instant::now();
    let status = loop {
        if let Some(s) = viewer.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > Duration::from_secs(400) {
            let _ = viewer.kill();
            break None;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let _ = xvfb.kill();
    let _ = xvfb.wait();
    let status = status.expect("the viewer finished within 400 s");
    assert!(status.success(), "viewer exit status {status}");
    let out = decode(&shot);
    let _ = std::fs::remove_file(&shot);
    assert_eq!((out.0, out.1), (640, 360));
    Some(out)
}

/// The pixels right of the side panel (320 pixels wide), row by row.
fn right_of_panel(w: u32, h: u32, rgb: &[u8]) -> impl Iterator<Item = [u8; 3]> + '_ {
    (0..h).flat_map(move |y| {
        (320..w).map(move |x| {
            let p = &rgb[((y * w + x) * 3) as usize..][..3];
            [p[0], p[1], p[2]]
        })
    })
}

/// Pixels right of the side panel that are blue (the fluid's colours; the background is
/// Bevy's dark grey clear colour, the container a light grey).
fn blue_pixels(w: u32, h: u32, rgb: &[u8]) -> Vec<[u8; 3]> {
    right_of_panel(w, h, rgb)
        .filter(|p| p[2] as i32 > p[0] as i32 + 40 && p[2] > 90)
        .collect()
}

#[test]
fn the_viewer_draws_particles_in_a_screenshot() {
    let Some((w, h, rgb)) = screenshot("the_viewer_draws_particles_in_a_screenshot", &[]) else {
        return;
    };
    let particles = blue_pixels(w, h, &rgb).len();
    assert!(
        particles > 300,
        "{particles} particle pixels in the screenshot"
    );
}

/// Warm-grey pixels right of the side panel: red above blue, which neither the blue
/// fluid, the grey container lines nor the dark background are.
fn stone_pixels(w: u32, h: u32, rgb: &[u8]) -> usize {
    right_of_panel(w, h, rgb)
        .filter(|p| p[0] as i32 > p[2] as i32 + 8 && p[0] >= p[1] && p[0] > 40)
        .count()
}

/// The bunny dam break draws its obstacle (the Stanford bunny) as a matt warm-grey solid;
/// the same scene without the obstacle (one change) has no such pixel. Both runs use the
/// scene at twice its spacing (2,560 particles instead of 20,480): Mesa's software
/// renderer drew the full scene at 0.1-0.2 frames a second (20 frames in 167 s), and one
/// run took over 400 s on a loaded CI machine.
#[test]
fn the_viewer_draws_the_obstacles() {
    let test = "the_viewer_draws_the_obstacles";
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/dam_break_bunny.fluid.ron"),
    )
    .unwrap();
    let (spacing, mesh) = ("spacing: 0.0125,", "\"../assets/meshes/bunny.obj\"");
    assert!(
        text.contains(spacing) && text.contains(mesh),
        "the bunny dam break changed"
    );
    let coarse = text
        .replacen(spacing, "spacing: 0.025,", 1)
        .replacen(mesh, "\"bunny.obj\"", 1);
    // In a folder of its own with the mesh beside it (the viewer's asset root is the
    // scene's folder outside the working directory; the scenes folder is read by other
    // tests).
    let dir = std::env::temp_dir().join(format!("fm_{test}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/meshes/bunny.obj"),
        dir.join("bunny.obj"),
    )
    .unwrap();
    let with = dir.join("with_bunny.fluid.ron");
    let bare = dir.join("bare.fluid.ron");
    std::fs::write(&with, &coarse).unwrap();
    let (head, rest) = coarse.split_once("    obstacles: [").unwrap();
    let (_, tail) = rest.split_once("    ],\n").unwrap();
    std::fs::write(&bare, format!("{head}{tail}")).unwrap();
    let shot = screenshot_of(test, with.to_str().unwrap(), &[]);
    let Some((w, h, rgb)) = shot else {
        let _ = std::fs::remove_dir_all(&dir);
        return;
    };
    let stone = stone_pixels(w, h, &rgb);
    if stone <= 300 {
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert!(stone > 300, "{stone} obstacle pixels in the screenshot");
    let shot = screenshot_of(test, bare.to_str().unwrap(), &[]);
    let _ = std::fs::remove_dir_all(&dir);
    let (w, h, rgb) = shot.unwrap();
    assert_eq!(
        stone_pixels(w, h, &rgb),
        0,
        "obstacle pixels without obstacles"
    );
}

/// `--surface`: the particles are hidden and the fluid's surface is drawn as water, lit:
/// water-blue pixels where the fluid is, and shaded (not one flat colour).
#[test]
fn the_viewer_draws_the_water_surface() {
    let Some((w, h, rgb)) = screenshot("the_viewer_draws_the_water_surface", &["--surface"]) else {
        return;
    };
    let water = blue_pixels(w, h, &rgb);
    assert!(water.len() > 300, "{} water pixels", water.len());
    // Water-blue: blue over green over red on average.
    let mean = |k: usize| water.iter().map(|p| p[k] as f64).sum::<f64>() / water.len() as f64;
    let (r, g, b) = (mean(0), mean(1), mean(2));
    assert!(b > g && g > r, "mean water colour ({r:.0}, {g:.0}, {b:.0})");
    // Lit and curved: the blue channel spreads over the mesh.
    let var = water.iter().map(|p| (p[2] as f64 - b).powi(2)).sum::<f64>() / water.len() as f64;
    assert!(var.sqrt() > 8.0, "blue spread {:.1}", var.sqrt());
}

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(path).expect("screenshot written"),
    ));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    let rgb = match info.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        c => panic!("unexpected colour type {c:?}"),
    };
    (info.width, info.height, rgb)
}

/// Editing the scene file on disk rebuilds the simulation (Bevy's file watcher, on with
/// the `viewer` feature), without restarting the app.
#[test]
fn editing_the_scene_file_hot_reloads_it() {
    use bevy::prelude::*;
    use bevy_fluid_morph::prelude::*;
    let dir = std::env::temp_dir().join(format!("fm_reload_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = |n: f32| {
        format!(
            "(fluid: (spacing: 0.05, blocks: [(min: (0, 0, 0), max: ({n}, 0.2, 0.2))]),
              container: (min: (0, 0, 0), max: (0.6, 0.4, 0.4)))"
        )
    };
    std::fs::write(dir.join("tank.fluid.ron"), scene(0.2)).unwrap();
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: dir.to_string_lossy().into(),
            watch_for_changes_override: Some(true),
            ..default()
        },
        FluidMorphPlugin::new().in_schedule(Update),
    ));
    let handle: Handle<ValidatedScene> =
        app.world().resource::<AssetServer>().load("tank.fluid.ron");
    app.insert_resource(ActiveFluidScene(handle));
    let count = |app: &App| {
        app.world()
            .get_resource::<FluidParticles>()
            .map(|f| f.len())
    };
    let wait = |app: &mut App, want: usize| {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(30) {
            app.update();
            if count(app) == Some(want) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    };
    assert!(wait(&mut app, 64), "first build: {:?}", count(&app));
    // Twice as long a block: twice the particles, after the watcher sees the change.
    std::thread::sleep(Duration::from_millis(300));
    std::fs::write(dir.join("tank.fluid.ron"), scene(0.4)).unwrap();
    assert!(wait(&mut app, 128), "after the edit: {:?}", count(&app));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The viewer's command line is clap's: `--help` lists the options, a typo is answered with
/// the option it resembles and a failing exit, a missing scene file is named.
#[test]
fn the_viewer_command_line_helps_and_names_mistakes() {
    let viewer = || Command::new(env!("CARGO_BIN_EXE_fluid-morph-viewer"));
    let help = viewer().arg("--help").output().unwrap();
    assert!(help.status.success());
    let text = String::from_utf8_lossy(&help.stdout);
    for opt in [
        "--surface",
        "--screenshot",
        "--substeps",
        "--size",
        "--timings",
        "--version",
    ] {
        assert!(text.contains(opt), "--help lacks {opt}:\n{text}");
    }
    let typo = viewer().arg("--surfce").output().unwrap();
    assert!(!typo.status.success());
    assert!(
        String::from_utf8_lossy(&typo.stderr).contains("--surface"),
        "{}",
        String::from_utf8_lossy(&typo.stderr)
    );
    let size = viewer().args(["--size", "10x10"]).output().unwrap();
    assert!(!size.status.success());
    assert!(String::from_utf8_lossy(&size.stderr).contains("--size"));
    let missing = viewer().arg("no/such.fluid.ron").output().unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no/such.fluid.ron"));
}
