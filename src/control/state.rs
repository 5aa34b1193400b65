//! The morph's runtime state: control particle sets, the current matching, the morph clock
//! and the scratch the control stages share. Present only in scenes with control.

use crate::control::energy::{ControlSet, ControlTiles};
use crate::control::spec::ControlParams;
use crate::morph::correspond::{Matching, correspond};
use bevy::prelude::*;
use glam::Vec3;

/// Everything the control stages need between steps.
#[derive(Resource, Debug, Clone)]
pub struct MorphState {
    /// Parameters in force.
    pub params: ControlParams,
    /// Voxelized control particles of every target, in sequence order (the scene's
    /// targets, then any requested at run time with `MorphTo`).
    pub sequence: Vec<Vec<Vec3>>,
    /// Index of the target being morphed to.
    pub current: usize,
    /// Source-to-target matching of the current morph.
    pub matching: Matching,
    /// Source control particle positions when the current morph started.
    pub start: Vec<Vec3>,
    /// Time since the current morph started (s).
    pub time: f32,
    /// Morph progress in `[0, 1]`.
    pub progress: f32,
    /// Transfer weights `(omega, theta)` of the current step.
    pub weights: (f32, f32),
    /// Whether the current morph has reached its target.
    pub finished: bool,
    /// Morph time at which the current morph reached its target (s).
    pub finished_at: Option<f32>,
    /// Whether the control has let go of the fluid (`release_after` passed since the last
    /// target was reached): no term acts until a new morph begins.
    pub released: bool,
    /// The source control particles as the control energy reads them (rebuilt each step).
    pub source_set: ControlSet,
    /// The target control particles as the control energy reads them (binned when a morph
    /// begins; only their scalings change between steps).
    pub target_set: ControlSet,
    /// The fluid's tiles near the source set and their candidates (rebuilt each step).
    pub source_tiles: ControlTiles,
    /// The same for the target set.
    pub target_tiles: ControlTiles,
    /// Fluid density at each source / target control particle (eq. 9).
    pub source_density: Vec<f32>,
    /// See `source_density`.
    pub target_density: Vec<f32>,
    /// Attraction scaling per source / target control particle.
    pub source_scale: Vec<f32>,
    /// See `source_scale`.
    pub target_scale: Vec<f32>,
    /// Control energy of the source set per fluid particle (`E_scp`).
    pub energy_source: Vec<Vec3>,
    /// Control energy of the target set per fluid particle (`E_tcp`).
    pub energy_target: Vec<Vec3>,
    /// The morph's own fluid, by particle id, and the morph it was last marked for: the
    /// particles within `2 H` of a source control particle when a morph of the sequence
    /// began, this one or an earlier one (water a released shape dropped stays the
    /// morph's). The spring pulls these back from any distance; other fluid (a pool the
    /// shape rises from) feels it only within `2 H`.
    pub members: Option<(usize, Vec<bool>)>,
    /// The morph's fluid that found no control particle of any set within `2 H` last step
    /// (splashed), in the fluid's current order: the spring searches these at any
    /// distance (scratch of the control energy stage).
    pub member_mask: Vec<bool>,
    /// Whether each fluid particle, by id, had a control particle of an active set within
    /// `2 H` last step (the spring's search).
    pub near_by_id: Vec<bool>,
    /// Per fluid particle in the current order, the same for this step (scratch).
    pub near_now: Vec<bool>,
}

/// Matches `source` with `target` the way the parameters say.
pub fn match_sets(params: &ControlParams, source: &[Vec3], target: &[Vec3]) -> Matching {
    correspond(source, target, params.matching, params.spacing)
}

impl MorphState {
    /// Starts the morph of the source control particles (at `source`) to target `index` of
    /// the sequence; returns that target set for [`crate::particles::TargetControlParticles`].
    pub fn begin(&mut self, index: usize, source: &[Vec3]) -> Vec<Vec3> {
        let set = self.sequence[index].clone();
        self.current = index;
        self.matching = match_sets(&self.params, source, &set);
        self.start = source.to_vec();
        self.time = 0.0;
        self.progress = 0.0;
        self.finished = false;
        self.finished_at = None;
        self.released = false;
        self.target_density.clear();
        self.target_density.resize(set.len(), 0.0);
        self.target_scale.clear();
        self.target_scale.resize(set.len(), 1.0);
        self.target_set
            .set_points(&set, &vec![Vec3::ZERO; set.len()]);
        set
    }

    /// Marks the morph's own fluid for the current morph if it is not marked yet (see
    /// [`MorphState::members`]), and fills [`MorphState::member_mask`] in the order of
    /// `fluid_position` / `fluid_id`.
    pub fn mark_members(&mut self, source: &[Vec3], fluid_position: &[Vec3], fluid_id: &[u32]) {
        let reach = 2.0 * self.params.radius;
        let stale = self
            .members
            .as_ref()
            .is_none_or(|(m, v)| *m != self.current || v.len() != fluid_id.len());
        if stale {
            // Members of the earlier morphs stay members.
            let mut by_id = match self.members.take() {
                Some((_, v)) if v.len() == fluid_id.len() => v,
                _ => vec![false; fluid_id.len()],
            };
            if !source.is_empty() {
                let grid = crate::grid::NeighbourGrid::over(source, reach);
                let r2 = reach * reach;
                for (p, &id) in fluid_position.iter().zip(fluid_id) {
                    let mut near = false;
                    grid.for_each_candidate(*p, |i| {
                        near |= p.distance_squared(source[i as usize]) <= r2;
                    });
                    by_id[id as usize] |= near;
                }
            }
            self.members = Some((self.current, by_id));
        }
        let by_id = &self.members.as_ref().expect("marked above").1;
        // Near last step: not splashed. (The first step of a run counts nobody near, so
        // the morph's fluid outside 2 H is searched for once.)
        self.near_by_id.resize(fluid_id.len(), false);
        let near = &self.near_by_id;
        self.member_mask.resize(fluid_id.len(), false);
        crate::parallel::for_each_mut(&mut self.member_mask, |i, m| {
            let id = fluid_id[i] as usize;
            *m = by_id[id] && !near[id];
        });
        self.near_now.clear();
        self.near_now.resize(fluid_id.len(), false);
    }

    /// Keeps this step's `near_now` by particle id for the next step's
    /// [`MorphState::mark_members`].
    pub fn keep_near(&mut self, fluid_id: &[u32]) {
        for (&id, &n) in fluid_id.iter().zip(&self.near_now) {
            self.near_by_id[id as usize] = n;
        }
    }
}
