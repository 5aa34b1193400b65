use bevy::prelude::*;
use bevy_fluid_morph::prelude::*;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let t: f64 = std::env::args().nth(2).unwrap().parse().unwrap();
    let scene = FluidScene::load(&path, &SimulationLimits::default()).unwrap();
    let mut app = App::new();
    app.add_plugins(FluidMorphPlugin::new());
    SimulationResources::from_scene(&scene, &SimulationLimits::default()).unwrap().insert_into(app.world_mut());
    app.world_mut().resource_mut::<SimulationClock>().stop_at = Some(t);
    while app.world().resource::<SimulationClock>().time < t - 1e-9 { app.world_mut().run_schedule(FluidStep); }
    let w = app.world();
    let f = w.resource::<FluidParticles>();
    let d = scene.fluid.spacing;
    let ymax = f.position.iter().map(|p| p.y).fold(0.0, f32::max);
    println!("ymax {ymax:.4}");
    for layer in 0..14 {
        let sel: Vec<usize> = (0..f.len()).filter(|&k| ((f.position[k].y / d).floor() as i32) == layer).collect();
        if sel.is_empty() { continue; }
        let p: f32 = sel.iter().map(|&k| f.pressure[k]).sum::<f32>() / sel.len() as f32;
        let r: f32 = sel.iter().map(|&k| f.density[k]).sum::<f32>() / sel.len() as f32;
        let y: f32 = sel.iter().map(|&k| f.position[k].y).sum::<f32>() / sel.len() as f32;
        println!("layer {layer} n {} y {y:.4} p {p:.1} rho {r:.2} rho g (ymax - y) {:.1}", sel.len(), 9810.0 * (ymax + 0.5 * d - y));
    }
}
