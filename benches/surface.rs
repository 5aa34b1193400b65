//! Surface rebuild cost: `cargo bench --bench surface`.
//!
//! What a surface rebuild (`surface::Reconstructor`, one thread, as `FluidSurfacePlugin`
//! and `run --surface` run it) costs on the viewer's scenes, at the library's default cell
//! size (0.5 spacings) and the viewer's (`viewer::SURFACE_CUBE_SIZE`, 0.75) and 1.0,
//! beside the fluid step it runs next to: the scene is run for 0.3 s of morph first, then
//! each cell size is reconstructed 5 times (the median is printed) and 10 fluid steps are
//! timed on all cores. A background rebuild keeps up when it takes less than the frames
//! between rebuilds (`every_frames` x the frame time).

#[path = "common/cpu.rs"]
mod cpu;
#[path = "common/step.rs"]
mod step;

use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::surface::{Reconstructor, SurfaceSettings};
use std::time::Instant;

fn main() {
    println!("{}", cpu::describe());
    println!(
        "| scene | fluid | step (ms, all cores) | cell (spacings) | triangles | rebuild (ms, 1 thread) |"
    );
    println!("|---|---|---|---|---|---|");
    for name in ["morph_quick", "bunny_morph"] {
        let path = format!("{}/scenes/{name}.fluid.ron", env!("CARGO_MANIFEST_DIR"));
        let scene = FluidScene::load(&path, &SimulationLimits::default())
            .unwrap()
            .into_scene();
        let sim = SimulationResources::from_scene(&scene, &SimulationLimits::default()).unwrap();
        let mut app = bevy_fluid_morph::headless_app(sim);
        let w = app.world_mut();
        while w.resource::<SimulationClock>().time < 0.3 {
            step::step(w);
        }
        let t = Instant::now();
        for _ in 0..10 {
            step::step(w);
        }
        let step_ms = t.elapsed().as_secs_f64() * 100.0;
        let positions = w.resource::<FluidParticles>().position.clone();
        let spacing = w.resource::<FluidParams>().spacing;
        let mut rec = Reconstructor::default();
        for cube in [0.5f32, 0.75, 1.0] {
            let settings = SurfaceSettings {
                cube_size: cube,
                ..SurfaceSettings::default()
            };
            let mut ms = Vec::new();
            let mut triangles = 0;
            for _ in 0..5 {
                let t = Instant::now();
                triangles = rec
                    .reconstruct(&positions, spacing, &settings)
                    .unwrap()
                    .triangles
                    .len();
                ms.push(t.elapsed().as_secs_f64() * 1000.0);
            }
            ms.sort_by(f64::total_cmp);
            println!(
                "| {name} | {} | {step_ms:.1} | {cube} | {triangles} | {:.1} |",
                positions.len(),
                ms[2]
            );
        }
    }
}
