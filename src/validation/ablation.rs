//! The paper's method one term at a time: each [`Variant`] changes one thing of a control
//! scene (or names a baseline method), and [`run_morph`] measures a run with the morph
//! measures of [`crate::metrics`] over its frames. `cargo bench --bench morph -- ablation`
//! prints the table (README, "What each term of the method buys"); `tests/morph.rs` pins
//! the claims it supports, each with two runs that differ in one thing only.

use crate::control::spec::{
    Attraction, AttractionScaling, ControlSpec, Preset, Spring, SpringReach, Term,
};
use crate::metrics::MorphMetrics;
use crate::morph::correspond::CorrespondenceSpec;
use crate::morph::mover::MoverSpec;
use crate::resources::{SimulationClock, StepStats};
use crate::run::measure;
use crate::scene::FluidScene;
use glam::Vec3;

/// One change to a control scene, or a baseline method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// The scene as it is (the `FengLiu2018` preset in the bundled scenes).
    Full,
    /// `spring: Off`.
    NoSpring,
    /// `velocity_constraint: Off`.
    NoVelocityConstraint,
    /// `spring: Off, velocity_constraint: Off`: the deforming constraint of Fig. 8 removed.
    NoConstraints,
    /// The spring only within `2 H` of a control particle (`reach: Local`), as the
    /// paper's nearest-particle search, instead of reaching the morph's own fluid anywhere.
    LocalSpring,
    /// `gravity_hold: Off`.
    NoGravityHold,
    /// `transfer: Off`: only the source control particles act (Fig. 7's comparison).
    NoTransfer,
    /// The attraction scaled by Thürey's `a_i` (eq. 5) instead of the fill-density `beta_i`
    /// (eq. 8), the weight unchanged.
    ThuereyScaling,
    /// `mover: ConstantSpeed(duration)` instead of the paper's geometric mover, arriving
    /// when the geometric one is 98 % of the way (`3.9 tau`).
    ConstantSpeedMover,
    /// `correspondence: OneToOne` (one target per source) instead of the eq. 4 clusters.
    OneToOne,
    /// `OneToOne` and `NoTransfer` together: against `NoTransfer`, the matching alone
    /// where only the source control particles act (the case eq. 4 is for: with the
    /// transfer, the target control particles fill the target whatever the matching).
    OneToOneNoTransfer,
    /// `preset: Thuerey2009`: the plain detail-preserving control the paper compares with.
    Thuerey2009,
    /// `preset: MadillMould2013`.
    MadillMould2013,
}

impl Variant {
    /// Every variant, in the order of the README's table.
    pub const ALL: [Variant; 13] = [
        Variant::Full,
        Variant::NoSpring,
        Variant::NoVelocityConstraint,
        Variant::NoConstraints,
        Variant::LocalSpring,
        Variant::NoGravityHold,
        Variant::NoTransfer,
        Variant::ThuereyScaling,
        Variant::ConstantSpeedMover,
        Variant::OneToOne,
        Variant::OneToOneNoTransfer,
        Variant::Thuerey2009,
        Variant::MadillMould2013,
    ];

    /// What the variant changes, as a table row names it.
    pub fn label(self) -> &'static str {
        match self {
            Variant::Full => "full method",
            Variant::NoSpring => "without spring",
            Variant::NoVelocityConstraint => "without velocity constraint",
            Variant::NoConstraints => "without both constraints",
            Variant::LocalSpring => "spring within 2H only",
            Variant::NoGravityHold => "without gravity hold",
            Variant::NoTransfer => "without transfer",
            Variant::ThuereyScaling => "Thuerey's a_i instead of fill density",
            Variant::ConstantSpeedMover => "constant-speed mover",
            Variant::OneToOne => "one-to-one instead of eq. 4 clusters",
            Variant::OneToOneNoTransfer => "one-to-one, without transfer",
            Variant::Thuerey2009 => "Thuerey2009 preset",
            Variant::MadillMould2013 => "MadillMould2013 preset",
        }
    }

    /// A short name, for a plot's point.
    pub fn short(self) -> &'static str {
        match self {
            Variant::Full => "full",
            Variant::NoSpring => "no spring",
            Variant::NoVelocityConstraint => "no vel. constraint",
            Variant::NoConstraints => "no constraints",
            Variant::LocalSpring => "spring 2H",
            Variant::NoGravityHold => "no hold",
            Variant::NoTransfer => "no transfer",
            Variant::ThuereyScaling => "a_i scaling",
            Variant::ConstantSpeedMover => "const. speed",
            Variant::OneToOne => "1:1",
            Variant::OneToOneNoTransfer => "1:1, no transfer",
            Variant::Thuerey2009 => "Thuerey2009",
            Variant::MadillMould2013 => "MadillMould2013",
        }
    }

    /// `control` with this variant's change (the scene's other fields kept).
    pub fn apply(self, control: &mut ControlSpec) {
        let params = control.resolve();
        match self {
            Variant::Full => {}
            Variant::NoSpring => control.spring = Some(Term::Off),
            Variant::NoVelocityConstraint => control.velocity_constraint = Some(Term::Off),
            Variant::NoConstraints => {
                control.spring = Some(Term::Off);
                control.velocity_constraint = Some(Term::Off);
            }
            Variant::LocalSpring => {
                if let Some(sp) = params.spring {
                    control.spring = Some(Term::On(Spring {
                        reach: SpringReach::Local,
                        ..sp
                    }));
                }
            }
            Variant::NoGravityHold => control.gravity_hold = Some(Term::Off),
            Variant::NoTransfer => {
                control.transfer = Some(crate::control::transfer::TransferSpec::Off)
            }
            Variant::ThuereyScaling => {
                if let Some(a) = params.attraction {
                    control.attraction = Some(Term::On(Attraction {
                        weight: a.weight,
                        scaling: AttractionScaling::Thuerey,
                    }));
                }
            }
            Variant::ConstantSpeedMover => {
                let duration = match params.mover {
                    MoverSpec::Geometric { time_constant, .. } => {
                        // exp(-t / tau) = 0.02.
                        time_constant * 50f32.ln()
                    }
                    MoverSpec::ConstantSpeed { duration } => duration,
                };
                control.mover = Some(MoverSpec::ConstantSpeed { duration });
            }
            Variant::OneToOne => control.correspondence = Some(CorrespondenceSpec::OneToOne),
            Variant::OneToOneNoTransfer => {
                Variant::OneToOne.apply(control);
                Variant::NoTransfer.apply(control);
            }
            Variant::Thuerey2009 => control.preset = Preset::Thuerey2009,
            Variant::MadillMould2013 => control.preset = Preset::MadillMould2013,
        }
    }

    /// `scene` with this variant's change; `None` for a scene without control.
    pub fn scene(self, scene: &FluidScene) -> Option<FluidScene> {
        let mut s = scene.clone();
        self.apply(s.control.as_mut()?);
        Some(s)
    }
}

/// `scene` under gravity `g` (m/s^2, downwards along y), the same otherwise.
pub fn with_gravity(scene: &FluidScene, g: f32) -> FluidScene {
    let mut s = scene.clone();
    s.gravity = Vec3::new(0.0, -g, 0.0);
    s
}

/// What [`run_morph`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphRun {
    /// The morph measures at the end.
    pub end: MorphMetrics,
    /// The most particles leaked at any measured frame.
    pub leaked_worst: usize,
    /// The mean of the detail energy over the measured frames (J/kg).
    pub detail_mean: f32,
    /// The mean of the mean vorticity over the measured frames (1/s).
    pub vorticity_mean: f32,
    /// The largest particle speed of any step (m/s).
    pub peak_speed: f32,
    /// Simulated time at which the first target was reached (s), if it was.
    pub reached_at: Option<f64>,
    /// Steps run.
    pub steps: u64,
    /// Position guard corrections (see [`StepStats::boundary_corrections`]).
    pub boundary_corrections: u64,
    /// Wall time of the run, measures included (s).
    pub wall_seconds: f64,
}

/// Runs the control scene `scene` for `duration` seconds, measuring it `frame_rate` times a
/// simulated second and at the end. `None` for a scene without control. If the simulation
/// halts, the measures cover the steps before it.
pub fn run_morph(scene: &FluidScene, duration: f64, frame_rate: f64) -> Option<MorphRun> {
    scene.control.as_ref()?;
    let start = std::time::Instant::now();
    let (mut app, _) = super::app_for(scene);
    let mut frames: Vec<MorphMetrics> = Vec::new();
    let mut next_frame = 1.0 / frame_rate;
    let mut peak_speed = 0.0f32;
    let mut reached_at = None;
    super::run_until(&mut app, duration, |w| {
        let t = w.resource::<SimulationClock>().time;
        peak_speed = peak_speed.max(w.resource::<StepStats>().max_speed);
        if reached_at.is_none()
            && w.get_resource::<crate::control::state::MorphState>()
                .is_some_and(|m| m.finished || m.current > 0)
        {
            reached_at = Some(t);
        }
        if t >= next_frame - 1e-9 {
            frames.extend(measure(w));
            next_frame += 1.0 / frame_rate;
        }
    });
    let w = app.world();
    let end = measure(w)?;
    frames.push(end);
    let mean = |f: fn(&MorphMetrics) -> f32| {
        (frames.iter().map(|m| f64::from(f(m))).sum::<f64>() / frames.len() as f64) as f32
    };
    Some(MorphRun {
        end,
        leaked_worst: frames.iter().map(|m| m.leaked).max().unwrap_or(0),
        detail_mean: mean(|m| m.detail_energy),
        vorticity_mean: mean(|m| m.mean_vorticity),
        peak_speed,
        reached_at,
        steps: w.resource::<SimulationClock>().steps,
        boundary_corrections: w.resource::<StepStats>().boundary_corrections,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::spec::Preset;

    fn control() -> ControlSpec {
        let text = "(spacing: 0.02, source: (kind: Sphere(radius: 0.05)), targets: [(kind: Sphere(radius: 0.05), translation: (0.2, 0, 0))])";
        ron::from_str(text).unwrap()
    }

    /// Each ablation changes what its label says and nothing else.
    #[test]
    fn each_variant_changes_one_thing() {
        let base = control().resolve();
        let changed = |v: Variant| {
            let mut c = control();
            v.apply(&mut c);
            c.resolve()
        };
        let p = changed(Variant::NoSpring);
        assert_eq!(
            (p.spring, p.velocity_constraint),
            (None, base.velocity_constraint)
        );
        assert_eq!(
            crate::control::spec::ControlParams {
                spring: base.spring,
                ..p
            },
            base
        );
        let p = changed(Variant::NoVelocityConstraint);
        assert_eq!(
            crate::control::spec::ControlParams {
                velocity_constraint: base.velocity_constraint,
                ..p
            },
            base
        );
        assert_eq!(p.velocity_constraint, None);
        let p = changed(Variant::NoConstraints);
        assert_eq!((p.spring, p.velocity_constraint), (None, None));
        let p = changed(Variant::LocalSpring);
        assert_eq!(p.spring.unwrap().reach, SpringReach::Local);
        assert_eq!(
            crate::control::spec::ControlParams {
                spring: base.spring,
                ..p
            },
            base
        );
        let p = changed(Variant::NoGravityHold);
        assert_eq!(p.gravity_hold, None);
        assert_eq!(
            crate::control::spec::ControlParams {
                gravity_hold: base.gravity_hold,
                ..p
            },
            base
        );
        let p = changed(Variant::ThuereyScaling);
        let a = p.attraction.unwrap();
        assert_eq!(a.scaling, AttractionScaling::Thuerey);
        assert_eq!(a.weight, base.attraction.unwrap().weight);
        assert_eq!(
            crate::control::spec::ControlParams {
                attraction: base.attraction,
                ..p
            },
            base
        );
        let p = changed(Variant::ConstantSpeedMover);
        let MoverSpec::ConstantSpeed { duration } = p.mover else {
            panic!("{:?}", p.mover)
        };
        // The default tau of 0.5 s: 98 % of the way after 1.96 s.
        assert!((duration - 1.956).abs() < 1e-3, "{duration}");
        assert_eq!(
            crate::control::spec::ControlParams {
                mover: base.mover,
                ..p
            },
            base
        );
        let p = changed(Variant::OneToOne);
        assert_eq!(p.matching, CorrespondenceSpec::OneToOne);
        assert_eq!(
            crate::control::spec::ControlParams {
                matching: base.matching,
                ..p
            },
            base
        );
        assert_eq!(changed(Variant::Full), base);
        let mut c = control();
        Variant::Thuerey2009.apply(&mut c);
        assert_eq!(c.preset, Preset::Thuerey2009);
    }
}
