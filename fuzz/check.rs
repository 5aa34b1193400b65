//! What the fuzzer checks for one input, shared with `tests/fuzz_regressions.rs`.

use bevy_fluid_morph::prelude::*;

/// Parses, validates and sets up `text` as a scene under small budgets, and runs two steps
/// of whatever builds. Panics (the failure the fuzzer looks for) if anything panics, if an
/// error does not name the file, or if a step leaves a non-finite particle without halting.
pub fn check(text: &str) {
    let limits = SimulationLimits {
        max_particles: 20_000,
        max_grid_cells: 200_000,
        max_mesh_bytes: 1 << 20,
        max_memory_bytes: 256 << 20,
    };
    // An empty asset folder: any mesh path is missing or outside it.
    let root = std::env::temp_dir().join("bfm_fuzz_empty_root");
    let _ = std::fs::create_dir_all(&root);
    let file = root.join("fuzz.fluid.ron");
    let scene = match FluidScene::from_ron_str_in(text, &file, &root, &limits) {
        Ok(s) => s,
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.contains("fuzz.fluid.ron"),
                "error without the file: {msg}"
            );
            return;
        }
    };
    let sim = match SimulationResources::from_scene(&scene, &limits) {
        Ok(s) => s,
        Err(e) => {
            assert!(!e.field.is_empty(), "error without a field: {}", e.reason);
            return;
        }
    };
    let mut app = bevy_fluid_morph::headless_app(sim);
    for _ in 0..2 {
        app.world_mut().run_schedule(FluidStep);
    }
    let w = app.world();
    if w.resource::<SimulationClock>().halted.is_none() {
        let f = w.resource::<FluidParticles>();
        assert!(
            f.position.iter().all(|p| p.is_finite()),
            "a non-finite position without a halt"
        );
    }
}
