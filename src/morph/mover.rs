//! The morph mover (§1.3.2, the paper's algorithm): source control particles glide to their
//! matched target positions.
//!
//! The paper moves each particle by `(t_i - p_i) / TS` per iteration while
//! `|move|^2 >= eps`. Per iteration means per simulation step; with an adaptive step that
//! would tie the morph's speed to the CFL condition, so the step is written in time: a
//! particle covers the fraction `1 - exp(-dt / tau)` of its remaining distance in a step of
//! `dt`, which is the paper's `1 / TS` for `TS = tau / dt` (to first order). It stops once
//! it is within `match_distance` of its target (the paper's `eps = (match_distance / TS)^2`).
//! The paper's text calls a larger `TS` faster while its formula makes it slower; we follow
//! the formula: larger `tau`, slower morph.
//!
//! Ease-in (not in the paper): the paper's mover is fastest at its first step, a jump from
//! rest to `distance / tau` that no fluid can follow, so the back of the fluid body trails
//! beyond the control's reach for the first tenths of a second of every morph (issue 19:
//! up to 220 of 10,572 particles in the default morph). With `ease_in = T` the rate `1 / tau`
//! ramps up as `smoothstep(t / T)` over the first `T` seconds of each morph ([`ease`]), so
//! the control particles start from rest; the morph arrives about `T / 2` later. `T = 0` is
//! the paper's mover.
//!
//! The constant-speed mover the paper rejects is kept as a baseline: every particle moves on
//! a straight line at the constant speed that brings it to its target at `duration`.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// How source control particles move.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MoverSpec {
    /// The paper's mover: geometric approach to the target.
    Geometric {
        /// Time constant `tau` (s): after `tau` a particle has covered 63 % of the way, after
        /// `3 tau` 95 %. Default 0.5 s.
        #[serde(default = "default_tau")]
        time_constant: f32,
        /// Stop moving within this distance of the target (m, 0 allowed: never stop).
        /// Default 1 mm.
        #[serde(default = "default_match")]
        match_distance: f32,
        /// Seconds over which the rate ramps up from 0 at the start of each morph
        /// (smoothstep; 0: the paper's mover, full speed at the first step). Default
        /// [`DEFAULT_EASE_IN`].
        #[serde(default = "default_ease_in")]
        ease_in: f32,
    },
    /// Baseline: straight line at constant speed, arriving at `duration`.
    ConstantSpeed {
        /// Time to arrive (s). Default 1.5 s.
        #[serde(default = "default_duration")]
        duration: f32,
    },
}

fn default_tau() -> f32 {
    0.5
}
fn default_match() -> f32 {
    0.001
}

/// The default ease-in (s), the shortest of those measured that keeps every fluid particle
/// of the default and quick morphs within the control's reach at every frame (README,
/// "Leaks at the start of a morph").
pub const DEFAULT_EASE_IN: f32 = 0.15;

fn default_ease_in() -> f32 {
    DEFAULT_EASE_IN
}

/// The mover's rate factor at morph time `t` (s) with ease-in `ease_in`:
/// `smoothstep(t / ease_in)` (0 at the start, 1 from `ease_in` on; 1 when `ease_in` is 0).
pub fn ease(t: f32, ease_in: f32) -> f32 {
    if ease_in <= 0.0 {
        return 1.0;
    }
    let s = (t / ease_in).clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}
fn default_duration() -> f32 {
    1.5
}

impl Default for MoverSpec {
    fn default() -> Self {
        MoverSpec::Geometric {
            time_constant: default_tau(),
            match_distance: default_match(),
            ease_in: default_ease_in(),
        }
    }
}

/// One geometric step: moves `position` towards `target` at the rate `rate / tau` (`rate`
/// the ease-in factor, [`ease`]; 1 for the paper's mover), sets `velocity` to the
/// displacement over `dt`. Returns how many particles are still moving.
pub fn geometric_step(
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    target: &[Vec3],
    time_constant: f32,
    match_distance: f32,
    rate: f32,
    dt: f32,
) -> usize {
    let frac = 1.0 - (-dt * rate / time_constant).exp();
    let md2 = match_distance * match_distance;
    let mut moving = 0;
    for ((p, v), t) in position.iter_mut().zip(velocity.iter_mut()).zip(target) {
        let rest = *t - *p;
        if rest.length_squared() >= md2 {
            let m = rest * frac;
            *p += m;
            *v = m / dt;
            moving += 1;
        } else {
            *v = Vec3::ZERO;
        }
    }
    moving
}

/// One constant-speed step at morph time `time` (after the step): positions on the straight
/// line from `start` to `target`, arriving at `duration`. Returns how many still move.
pub fn constant_speed_step(
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    start: &[Vec3],
    target: &[Vec3],
    duration: f32,
    time: f32,
    dt: f32,
) -> usize {
    let s = (time / duration).clamp(0.0, 1.0);
    let moving = if time < duration { position.len() } else { 0 };
    for (((p, v), a), b) in position
        .iter_mut()
        .zip(velocity.iter_mut())
        .zip(start)
        .zip(target)
    {
        let next = *a + (*b - *a) * s;
        *v = if dt > 0.0 {
            (next - *p) / dt
        } else {
            Vec3::ZERO
        };
        *p = next;
    }
    moving
}

/// Morph progress in `[0, 1]`: `1 - remaining / initial` summed over the particles.
pub fn progress(position: &[Vec3], start: &[Vec3], target: &[Vec3]) -> f32 {
    let mut init = 0.0f64;
    let mut rest = 0.0f64;
    for ((p, a), t) in position.iter().zip(start).zip(target) {
        init += a.distance(*t) as f64;
        rest += p.distance(*t) as f64;
    }
    if init <= 0.0 {
        1.0
    } else {
        (1.0 - rest / init).clamp(0.0, 1.0) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometric_mover_approaches_monotonically_and_stops() {
        let target = vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, -0.5, 0.2)];
        let mut p = vec![Vec3::ZERO, Vec3::ZERO];
        let mut v = vec![Vec3::ZERO; 2];
        let dt = 0.01;
        let mut last = [f32::INFINITY; 2];
        let mut steps = 0;
        loop {
            let moving = geometric_step(&mut p, &mut v, &target, 0.2, 0.001, 1.0, dt);
            for k in 0..2 {
                let d = p[k].distance(target[k]);
                assert!(d <= last[k], "distance grew");
                last[k] = d;
            }
            steps += 1;
            if moving == 0 {
                break;
            }
            assert!(steps < 10_000);
        }
        // Stopped within the match distance, and not before: one step earlier it was out.
        assert!(last.iter().all(|&d| d < 0.001));
        // Time to cover 1 m down to 1 mm: tau ln(1000) = 1.38 s.
        let t = steps as f32 * dt;
        assert!((t - 0.2 * 1000f32.ln()).abs() < 0.03, "took {t} s");
        // After the stop velocities are zero.
        assert!(v.iter().all(|v| *v == Vec3::ZERO));
    }

    #[test]
    fn first_step_moves_one_over_ts_of_the_way() {
        // tau = TS dt: the paper's first move is (t - p) / TS.
        let (ts, dt) = (50.0f32, 0.002f32);
        let mut p = vec![Vec3::ZERO];
        let mut v = vec![Vec3::ZERO];
        geometric_step(&mut p, &mut v, &[Vec3::X], ts * dt, 1e-6, 1.0, dt);
        assert!((p[0].x * ts - 1.0).abs() < 0.02, "{}", p[0].x);
        assert!((v[0].x - p[0].x / dt).abs() < 1e-3);
    }

    #[test]
    fn ease_in_starts_from_rest_and_reaches_the_papers_rate() {
        assert_eq!(ease(0.0, 0.3), 0.0);
        assert_eq!(ease(0.3, 0.3), 1.0);
        assert_eq!(ease(5.0, 0.3), 1.0);
        assert_eq!(ease(0.0, 0.0), 1.0);
        assert!((ease(0.15, 0.3) - 0.5).abs() < 1e-6);
        // Stepping with the ease: the speed starts from (near) rest, and by the end of the
        // ease the remaining distance is exp(-(T / 2) / tau) of the start, the paper's
        // mover run for T / 2 (the ramp's integral).
        let (tau, ease_in, dt) = (0.5f32, 0.3f32, 1e-4f32);
        let mut p = vec![Vec3::ZERO];
        let mut v = vec![Vec3::ZERO];
        let mut speeds = Vec::new();
        let n = (ease_in / dt).round() as usize;
        for k in 0..n {
            let t = (k as f32 + 0.5) * dt;
            geometric_step(&mut p, &mut v, &[Vec3::X], tau, 0.0, ease(t, ease_in), dt);
            speeds.push(v[0].x);
        }
        assert!(speeds[0] < 1e-3 * (1.0 / tau), "first speed {}", speeds[0]);
        // It rises over the first half of the ease (later the shrinking distance wins).
        let samples: Vec<f32> = (0..=4).map(|k| speeds[k * (n / 2 - 1) / 4]).collect();
        assert!(
            samples.windows(2).all(|w| w[1] > w[0]),
            "speed rises: {samples:?}"
        );
        let rest = 1.0 - p[0].x;
        let want = (-(ease_in / 2.0) / tau).exp();
        assert!((rest - want).abs() < 1e-3, "{rest} vs {want}");
    }

    #[test]
    fn constant_speed_arrives_on_time_on_a_straight_line() {
        let start = vec![Vec3::ZERO];
        let target = vec![Vec3::new(2.0, 0.0, 0.0)];
        let mut p = start.clone();
        let mut v = vec![Vec3::ZERO];
        let dt = 0.1;
        for k in 1..=20 {
            constant_speed_step(&mut p, &mut v, &start, &target, 1.0, k as f32 * dt, dt);
            if k < 10 {
                assert!((v[0].x - 2.0).abs() < 1e-4, "constant speed");
            }
        }
        assert_eq!(p[0], target[0]);
        assert_eq!(v[0], Vec3::ZERO);
        assert!((progress(&p, &start, &target) - 1.0).abs() < 1e-6);
    }
}
