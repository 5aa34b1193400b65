use bevy::prelude::*;
use bevy_fluid_morph::prelude::*;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let steps: u32 = std::env::args().nth(2).unwrap().parse().unwrap();
    let scene = FluidScene::load(&path, &SimulationLimits::default()).unwrap();
    let mut app = App::new();
    app.add_plugins(FluidMorphPlugin::new());
    SimulationResources::from_scene(&scene, &SimulationLimits::default()).unwrap().insert_into(app.world_mut());
    for s in 0..steps {
        app.world_mut().run_schedule(FluidStep);
        let w = app.world();
        let f = w.resource::<FluidParticles>();
        let st = w.resource::<StepStats>();
        let mut worst = (0.0f32, Vec3::ZERO, Vec3::ZERO);
        for k in 0..f.len() { let v = f.velocity[k].length(); if v > worst.0 { worst = (v, f.position[k], f.velocity[k]); } }
        if s % (steps / 20).max(1) == 0 || s == steps - 1 {
        println!("step {s} t {:.3} it {} div {} err {:.4} max {:.3} vmax {:.3} at {:.2?} corr {}", w.resource::<SimulationClock>().time, st.pressure_iterations, st.divergence_iterations, st.density_error_avg, st.density_error_max, worst.0, (worst.1 / scene.fluid.spacing).to_array(), st.boundary_corrections);
        }
    }
}
