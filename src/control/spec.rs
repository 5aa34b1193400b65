//! The `control` section of a scene: shapes, correspondence, mover, each control term and
//! the transfer, with presets for the methods the paper compares. A preset is only named
//! defaults: every field given in the scene overrides it.

use crate::check::{FieldError, finite, positive};
use crate::control::transfer::TransferSpec;
use crate::morph::correspond::{CorrespondenceSpec, SortOrder};
use crate::morph::mover::MoverSpec;
use crate::morph::shape::ShapeSpec;
use serde::{Deserialize, Serialize};

/// Named defaults for the methods the paper compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Preset {
    /// Feng & Liu 2018, the full method: eq. 4 clusters, the geometric mover, fill-density
    /// attraction, velocity correction, spring and velocity constraints, energy transfer
    /// driven by morph progress.
    #[default]
    FengLiu2018,
    /// Thürey et al. 2009, the plain detail-preserving control the paper compares with in
    /// Fig. 8: the moving source control particles attract the fluid with Thürey's `a_i`
    /// scaling and velocity correction; no deforming constraint (spring, velocity
    /// constraint) and no energy transfer.
    Thuerey2009,
    /// Madill & Mould 2013: one source per target (one-to-one), no energy transfer, no
    /// constraints.
    MadillMould2013,
}

/// How the attraction is scaled per control particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum AttractionScaling {
    /// Eq. 8: `beta_i = 1 + rho_0 / (rho_i + mu)`.
    FillDensity {
        /// `mu` (kg/m^3), not zero.
        mu: f32,
    },
    /// Eq. 5 with Thürey's `a_i = 1 - min(1, rho_i / rho_0)`.
    Thuerey,
    /// No scaling (`1`).
    Unscaled,
}

/// A control term that can be switched off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Term<T> {
    /// The term does not run.
    Off,
    /// The term runs with these parameters.
    On(T),
}

/// Eq. 7 / 5 attraction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attraction {
    /// `w_a` (m/s^2); negative repels.
    pub weight: f32,
    /// Per-control-particle scaling.
    pub scaling: AttractionScaling,
}

/// Eq. 11-12 spring constraint (see `control::energy::add_control`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spring {
    /// `psi` (m/s^2): the largest pull.
    pub strength: f32,
    /// `gamma` (dimensionless); the rest distance is `gamma / delta`.
    pub gamma: f32,
    /// `delta` (1/m): steepness of the sigmoid.
    pub delta: f32,
    /// Which fluid the spring reaches beyond `2 H` (default `MorphFluid`).
    #[serde(default)]
    pub reach: SpringReach,
}

/// How far the spring looks for a fluid particle's nearest control particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum SpringReach {
    /// The morph's own fluid (within `2 H` of a source control particle when the morph
    /// began) at any distance, so water that splashed away is pulled back wherever it
    /// went; other fluid (a pool the shape rises from) only within `2 H`.
    #[default]
    MorphFluid,
    /// Every fluid particle only within `2 H` (a particle farther from every control
    /// particle feels no spring).
    Local,
}

/// The `control` section of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// Named defaults (default `FengLiu2018`).
    #[serde(default)]
    pub preset: Preset,
    /// Control particle lattice spacing of the targets (m).
    pub spacing: f32,
    /// Lattice spacing of the source control particles (m, default `spacing`). A coarser
    /// source gives fewer source than target particles (`r > 1`) for shapes of equal
    /// volume, as in the paper's Table 1.
    #[serde(default)]
    pub source_spacing: Option<f32>,
    /// Control radius `H` (m, default 2 x spacing).
    #[serde(default)]
    pub radius: Option<f32>,
    /// The source shape (usually the fluid's starting shape).
    pub source: ShapeSpec,
    /// Targets, morphed to in order (at least one).
    pub targets: Vec<ShapeSpec>,
    /// Correspondence (default per preset).
    #[serde(default)]
    pub correspondence: Option<CorrespondenceSpec>,
    /// Mover (default per preset).
    #[serde(default)]
    pub mover: Option<MoverSpec>,
    /// Eq. 7 / 5 attraction (`w_a`, scaling).
    #[serde(default)]
    pub attraction: Option<Term<Attraction>>,
    /// Eq. 6 velocity correction weight `w_v` (1/s).
    #[serde(default)]
    pub velocity_correction: Option<Term<f32>>,
    /// Eq. 10 energy scale `zeta` (default 1).
    #[serde(default)]
    pub coarse_scale: Option<f32>,
    /// Eq. 11-12 spring constraint.
    #[serde(default)]
    pub spring: Option<Term<Spring>>,
    /// Eq. 13-14 velocity constraint strength `eta` (1/s).
    #[serde(default)]
    pub velocity_constraint: Option<Term<f32>>,
    /// The gravity hold (not in the paper): the fraction `k` of gravity the control
    /// carries for the fluid its control particles cover, `-k g min(1, sum W~ / S)` per
    /// set (`S`: the sum of a particle inside a filled control lattice), blended by the
    /// transfer like every term. 1 holds the shape's water as if weightless; water that
    /// leaves the shape falls. Default `On(1.0)` in `FengLiu2018`, `Off` in the baselines.
    #[serde(default)]
    pub gravity_hold: Option<Term<f32>>,
    /// Eq. 16 transfer schedule.
    #[serde(default)]
    pub transfer: Option<TransferSpec>,
    /// A target is reached when the morph progress exceeds this (default 0.98); the next
    /// target of the sequence then starts.
    #[serde(default)]
    pub finish_progress: Option<f32>,
    /// Seconds after the last target of the sequence is reached when the control lets go
    /// of the fluid (every term stops; under gravity the shape falls). Default: never. A
    /// `MorphTo` request afterwards takes hold again.
    #[serde(default)]
    pub release_after: Option<f32>,
}

/// The control parameters in force: preset defaults with the scene's overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlParams {
    /// The preset whose defaults the values not set by the scene come from.
    pub preset: Preset,
    /// Control spacing of the targets (m).
    pub spacing: f32,
    /// Control spacing of the source (m).
    pub source_spacing: f32,
    /// Control radius `H` (m).
    pub radius: f32,
    /// Correspondence.
    pub matching: CorrespondenceSpec,
    /// Mover.
    pub mover: MoverSpec,
    /// Attraction, if on.
    pub attraction: Option<Attraction>,
    /// `w_v`, if on.
    pub velocity_correction: Option<f32>,
    /// `zeta`.
    pub coarse_scale: f32,
    /// Spring, if on.
    pub spring: Option<Spring>,
    /// `eta`, if on.
    pub velocity_constraint: Option<f32>,
    /// The gravity hold's fraction `k`, if on.
    pub gravity_hold: Option<f32>,
    /// Transfer schedule.
    pub transfer: TransferSpec,
    /// Progress at which a target counts as reached.
    pub finish_progress: f32,
    /// Seconds after the last target is reached when the control lets go, if ever.
    pub release_after: Option<f32>,
}

impl ControlParams {
    /// The longest step the explicit integration of the control terms stays stable at (s).
    ///
    /// The velocity terms relax a fluid velocity at the rate
    /// `k = |zeta w_v| S + |eta|` (1/s), with `S = 1.5 (pi / 8) (H / s)^3` a bound on the
    /// sum of the normalised kernel `W~` over control particles at spacing `s` within `H`
    /// (`W~(0) = 1`, `integral W~ = pi H^3 / 8` for the cubic spline); explicit Euler needs
    /// `k dt < 2` and both control sets may act at once, so `dt <= 1 / (2 k)`. The spring
    /// is a stiffness of at most `psi delta / 2` per set (`d/dd psi (2 f(d) - 1)`), an
    /// angular frequency `sqrt(psi delta)` for both sets, held at `dt <= 1 / omega`. The
    /// attraction is a bounded acceleration, which the CFL condition's acceleration term
    /// already limits. With the presets' constants this is far above `dt_max`.
    pub fn time_step_limit(&self) -> f32 {
        let s = self.spacing.min(self.source_spacing);
        let sum_w = 1.5 * std::f32::consts::PI / 8.0 * (self.radius / s).powi(3);
        let k = (self.coarse_scale * self.velocity_correction.unwrap_or(0.0)).abs() * sum_w
            + self.velocity_constraint.unwrap_or(0.0).abs();
        let mut dt = if k > 0.0 { 0.5 / k } else { f32::INFINITY };
        if let Some(sp) = self.spring {
            let omega2 = (sp.strength * sp.delta).abs();
            if omega2 > 0.0 {
                dt = dt.min(1.0 / omega2.sqrt());
            }
        }
        dt
    }
}

fn term<T: Copy>(t: Option<Term<T>>, default: Option<T>) -> Option<T> {
    match t {
        None => default,
        Some(Term::Off) => None,
        Some(Term::On(v)) => Some(v),
    }
}

impl ControlSpec {
    /// The parameters in force.
    pub fn resolve(&self) -> ControlParams {
        let s = self.spacing;
        // Default constants, chosen for control spacings around 1-2 fluid spacings and
        // gravity on: attraction a few g, rates of a few per second, the spring's rest
        // distance at half a control spacing.
        let spring = Spring {
            strength: 20.0,
            gamma: 6.0,
            delta: 12.0 / s,
            reach: SpringReach::MorphFluid,
        };
        let (matching, attraction, w_v, spring, eta, transfer, hold) = match self.preset {
            Preset::FengLiu2018 => (
                CorrespondenceSpec::Clusters {
                    order: SortOrder::Lexicographic,
                },
                Attraction {
                    weight: 40.0,
                    scaling: AttractionScaling::FillDensity { mu: 100.0 },
                },
                Some(4.0),
                Some(spring),
                Some(2.0),
                TransferSpec::Progress,
                Some(1.0),
            ),
            Preset::Thuerey2009 => (
                CorrespondenceSpec::default(),
                Attraction {
                    weight: 40.0,
                    scaling: AttractionScaling::Thuerey,
                },
                Some(4.0),
                None,
                None,
                TransferSpec::Off,
                None,
            ),
            Preset::MadillMould2013 => (
                CorrespondenceSpec::OneToOne,
                Attraction {
                    weight: 40.0,
                    scaling: AttractionScaling::Unscaled,
                },
                Some(4.0),
                None,
                None,
                TransferSpec::Off,
                None,
            ),
        };
        ControlParams {
            preset: self.preset,
            spacing: s,
            source_spacing: self.source_spacing.unwrap_or(s),
            radius: self.radius.unwrap_or(2.0 * s),
            matching: self.correspondence.unwrap_or(matching),
            mover: self.mover.unwrap_or_default(),
            attraction: term(self.attraction, Some(attraction)),
            velocity_correction: term(self.velocity_correction, w_v),
            coarse_scale: self.coarse_scale.unwrap_or(1.0),
            spring: term(self.spring, spring),
            velocity_constraint: term(self.velocity_constraint, eta),
            gravity_hold: term(self.gravity_hold, hold),
            transfer: self.transfer.unwrap_or(transfer),
            finish_progress: self.finish_progress.unwrap_or(0.98),
            release_after: self.release_after,
        }
    }

    /// This spec with the parameters `p` in force (edited live, e.g. in the viewer), for
    /// saving: `p`'s preset, and an override for each value that differs from that
    /// preset's default, none where it does not (so `with_params(p).resolve() == p`). The
    /// shapes and the spacings are kept: they are fixed once the control particles exist.
    pub fn with_params(&self, p: &ControlParams) -> ControlSpec {
        let mut s = ControlSpec {
            preset: p.preset,
            correspondence: None,
            mover: None,
            attraction: None,
            velocity_correction: None,
            coarse_scale: None,
            spring: None,
            velocity_constraint: None,
            gravity_hold: None,
            transfer: None,
            finish_progress: None,
            release_after: None,
            ..self.clone()
        };
        let base = s.resolve();
        fn set<T: Copy + PartialEq>(out: &mut Option<Term<T>>, want: Option<T>, base: Option<T>) {
            if want != base {
                *out = Some(want.map_or(Term::Off, Term::On));
            }
        }
        if p.matching != base.matching {
            s.correspondence = Some(p.matching);
        }
        if p.mover != base.mover {
            s.mover = Some(p.mover);
        }
        set(&mut s.attraction, p.attraction, base.attraction);
        set(
            &mut s.velocity_correction,
            p.velocity_correction,
            base.velocity_correction,
        );
        if p.coarse_scale != base.coarse_scale {
            s.coarse_scale = Some(p.coarse_scale);
        }
        set(&mut s.spring, p.spring, base.spring);
        set(
            &mut s.velocity_constraint,
            p.velocity_constraint,
            base.velocity_constraint,
        );
        set(&mut s.gravity_hold, p.gravity_hold, base.gravity_hold);
        if p.transfer != base.transfer {
            s.transfer = Some(p.transfer);
        }
        if p.finish_progress != base.finish_progress {
            s.finish_progress = Some(p.finish_progress);
        }
        s.release_after = p.release_after;
        s
    }

    /// Checks every number, naming the sub-field (relative to `control`).
    pub fn check(&self) -> Result<(), FieldError> {
        let pos = positive;
        let fin = finite;
        pos("spacing", self.spacing)?;
        if let Some(v) = self.source_spacing {
            pos("source_spacing", v)?;
        }
        if let Some(r) = self.radius {
            pos("radius", r)?;
        }
        self.source.check().map_err(|e| e.within("source"))?;
        if self.targets.is_empty() {
            return Err(FieldError::new(
                "targets",
                "needs at least one target shape",
            ));
        }
        for (i, t) in self.targets.iter().enumerate() {
            t.check().map_err(|e| e.within(&format!("targets[{i}]")))?;
        }
        if let Some(MoverSpec::Geometric {
            time_constant,
            match_distance,
            ease_in,
        }) = self.mover
        {
            pos("mover.time_constant", time_constant)?;
            if !(ease_in.is_finite() && ease_in >= 0.0) {
                return Err(FieldError::new(
                    "mover.ease_in",
                    format!("must be a finite number >= 0 (s), got {ease_in}"),
                ));
            }
            // Zero is allowed: the paper's `eps = 0`, the particles never stop (they close
            // the remaining distance geometrically).
            if !(match_distance.is_finite() && match_distance >= 0.0) {
                return Err(FieldError::new(
                    "mover.match_distance",
                    format!("must be a finite number >= 0, got {match_distance}"),
                ));
            }
        }
        if let Some(MoverSpec::ConstantSpeed { duration }) = self.mover {
            pos("mover.duration", duration)?;
        }
        if let Some(Term::On(a)) = self.attraction {
            fin("attraction.weight", a.weight)?;
            if let AttractionScaling::FillDensity { mu } = a.scaling
                && !(mu.is_finite() && mu != 0.0)
            {
                return Err(FieldError::new(
                    "attraction.scaling.mu",
                    format!("must be finite and not zero (eq. 8), got {mu}"),
                ));
            }
        }
        if let Some(Term::On(w)) = self.velocity_correction {
            fin("velocity_correction", w)?;
        }
        if let Some(z) = self.coarse_scale {
            fin("coarse_scale", z)?;
        }
        if let Some(Term::On(s)) = self.spring {
            fin("spring.strength", s.strength)?;
            fin("spring.gamma", s.gamma)?;
            pos("spring.delta", s.delta)?;
        }
        if let Some(Term::On(e)) = self.velocity_constraint {
            fin("velocity_constraint", e)?;
        }
        if let Some(Term::On(k)) = self.gravity_hold
            && !(k.is_finite() && k >= 0.0)
        {
            return Err(FieldError::new(
                "gravity_hold",
                format!("must be a finite number >= 0 (1 carries all of gravity), got {k}"),
            ));
        }
        match self.transfer {
            Some(TransferSpec::Linear { duration })
            | Some(TransferSpec::Smoothstep { duration }) => pos("transfer.duration", duration)?,
            _ => {}
        }
        if let Some(r) = self.release_after
            && !(r.is_finite() && r >= 0.0)
        {
            return Err(FieldError::new(
                "release_after",
                format!("must be a finite number of seconds >= 0, got {r}"),
            ));
        }
        if let Some(p) = self.finish_progress
            && !(p > 0.0 && p <= 1.0)
        {
            return Err(FieldError::new(
                "finish_progress",
                format!("must be in (0, 1], got {p}"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(preset: &str) -> ControlSpec {
        ron::from_str(&format!(
            "(preset: {preset}, spacing: 0.02, source: (kind: Sphere(radius: 0.05)), targets: [(kind: Sphere(radius: 0.05))])"
        ))
        .unwrap()
    }

    /// Saving live edits gives a spec that resolves to exactly the edited parameters, and
    /// an unedited spec saves with no override at all.
    #[test]
    fn with_params_round_trips_live_edits() {
        for preset in ["FengLiu2018", "Thuerey2009", "MadillMould2013"] {
            let s = spec(preset);
            assert_eq!(
                s.with_params(&s.resolve()),
                s,
                "{preset}: no edit, no override"
            );
            let mut p = s.resolve();
            p.preset = Preset::FengLiu2018;
            p.velocity_correction = None;
            p.coarse_scale = 0.5;
            p.gravity_hold = Some(0.3);
            p.release_after = Some(1.5);
            p.mover = MoverSpec::ConstantSpeed { duration: 2.0 };
            if let Some(sp) = p.spring.as_mut() {
                sp.reach = SpringReach::Local;
            }
            let saved = s.with_params(&p);
            assert_eq!(saved.resolve(), p, "{preset}");
            assert_eq!(saved.velocity_correction, Some(Term::Off));
            assert_eq!(saved.preset, Preset::FengLiu2018);
        }
    }
}
