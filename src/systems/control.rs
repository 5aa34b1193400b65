//! The control stages' systems: `ControlEnergy` (eq. 5-15 per control set) and
//! `TransferBlend` (eq. 16), thin over [`crate::control::energy`]. They exist in the
//! schedule for every app but run only when the scene has control ([`MorphState`]
//! present).

use crate::control::energy::{
    Hold, Terms, add_control, fill_density_scaling, filled_kernel_sum, thuerey_scaling,
};
use crate::control::spec::{AttractionScaling, SpringReach};
use crate::control::state::MorphState;
use crate::particles::{FluidParticles, SourceControlParticles, TargetControlParticles};
use crate::resources::{FluidParams, FluidSettings};
use crate::with_kernel;
use bevy::prelude::*;
use glam::Vec3;

/// Run condition: the scene has control.
pub fn control_enabled(state: Option<Res<MorphState>>) -> bool {
    state.is_some()
}

/// ControlEnergy: densities at the control particles, their attraction scaling, and the
/// control energy of each set that acts this step.
pub fn control_energy(
    params: Res<FluidParams>,
    settings: Res<FluidSettings>,
    fluid: Res<FluidParticles>,
    source: Res<SourceControlParticles>,
    target: Res<TargetControlParticles>,
    mut state: ResMut<MorphState>,
) {
    let st = &mut *state;
    let p = st.params.clone();
    let (omega, theta) = blend_weights(st);
    st.weights = (omega, theta);
    let n = fluid.len();
    st.energy_source.clear();
    st.energy_source.resize(n, Vec3::ZERO);
    st.energy_target.clear();
    st.energy_target.resize(n, Vec3::ZERO);
    st.source_set
        .set_points(&source.0.position, &source.0.velocity);
    let far_reach = p.spring.is_some_and(|s| s.reach == SpringReach::MorphFluid);
    if far_reach {
        st.mark_members(&source.0.position, &fluid.position, &fluid.id);
    } else {
        st.member_mask.clear();
        // The terms write the flags whether or not they are read: kept at the fluid's
        // size, so no scratch is allocated in the step.
        st.near_now.resize(n, false);
    }
    with_kernel!(params.kernel, p.radius, |k| {
        let sets: [(bool, bool); 2] = [(omega > 0.0, true), (theta > 0.0, false)];
        for (active, is_source) in sets {
            if !active {
                continue;
            }
            let MorphState {
                source_set,
                target_set,
                source_tiles,
                target_tiles,
                source_density,
                target_density,
                source_scale,
                target_scale,
                energy_source,
                energy_target,
                member_mask,
                near_now,
                ..
            } = st;
            let (pos, set, tiles, density, scale, out) = if is_source {
                (
                    &source.0.position,
                    source_set,
                    source_tiles,
                    source_density,
                    source_scale,
                    energy_source,
                )
            } else {
                (
                    &target.0.position,
                    target_set,
                    target_tiles,
                    target_density,
                    target_scale,
                    energy_target,
                )
            };
            density.resize(pos.len(), 0.0);
            scale.resize(pos.len(), 1.0);
            let scaling = p.attraction.map(|a| a.scaling).filter(|s| {
                matches!(
                    s,
                    AttractionScaling::FillDensity { .. } | AttractionScaling::Thuerey
                )
            });
            // One search of the set per fluid tile, for eq. 9 and the terms.
            tiles.build(
                &k,
                set,
                &fluid.position,
                p.spring.is_some(),
                scaling.is_some(),
            );
            match scaling {
                Some(scaling) => {
                    tiles.density(set, params.particle_mass, density);
                    match scaling {
                        AttractionScaling::FillDensity { mu } => {
                            fill_density_scaling(density, params.rest_density, mu, scale)
                        }
                        _ => thuerey_scaling(density, params.rest_density, scale),
                    }
                }
                _ => scale.iter_mut().for_each(|s| *s = 1.0),
            }
            set.set_scale(scale);
            if far_reach && !set.far_prepared() {
                set.prepare_far(p.radius);
            }
            let terms = Terms {
                w_a: p.attraction.map_or(0.0, |a| a.weight),
                w_v: p.velocity_correction.unwrap_or(0.0),
                zeta: p.coarse_scale,
                spring: p.spring,
                eta: p.velocity_constraint,
                hold: p.gravity_hold.map(|fraction| {
                    let spacing = if is_source {
                        p.source_spacing
                    } else {
                        p.spacing
                    };
                    Hold {
                        acceleration: -fraction * settings.gravity,
                        filled_sum: filled_kernel_sum(&k, spacing),
                    }
                }),
            };
            add_control(
                &k,
                set,
                tiles,
                &fluid.position,
                &fluid.velocity,
                &terms,
                out,
                member_mask,
                near_now,
            );
        }
    });
    if far_reach {
        st.keep_near(&fluid.id);
    }
}

/// `(omega, theta)` of eq. 16 for the current morph state; both zero once the control
/// has let go ([`MorphState::released`]).
fn blend_weights(st: &MorphState) -> (f32, f32) {
    if st.released {
        return (0.0, 0.0);
    }
    st.params.transfer.weights(st.time, st.progress)
}

/// TransferBlend: `a_j += omega E_scp(j) + theta E_tcp(j)` (eq. 16).
pub fn transfer_blend(state: Res<MorphState>, mut fluid: ResMut<FluidParticles>) {
    let (omega, theta) = state.weights;
    let (es, et) = (&state.energy_source, &state.energy_target);
    crate::parallel::for_each_mut(&mut fluid.acceleration, |j, a| {
        *a += omega * es[j] + theta * et[j];
    });
}
