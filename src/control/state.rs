//! The morph's runtime state: control particle sets, the current matching, the morph clock
//! and the scratch the control stages share. Present only in scenes with control.

use crate::control::energy::ControlSet;
use crate::control::spec::{ControlParams, Matching as MatchingMode};
use crate::morph::correspond::{Matching, cluster, correspond, sorted};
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
    /// The source control particles as the control energy reads them (rebuilt each step).
    pub source_set: ControlSet,
    /// The target control particles as the control energy reads them (binned when a morph
    /// begins; only their scalings change between steps).
    pub target_set: ControlSet,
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
}

/// Matches `source` with `target` the way the parameters say.
pub fn match_sets(params: &ControlParams, source: &[Vec3], target: &[Vec3]) -> Matching {
    match params.matching {
        MatchingMode::Spec(spec) => correspond(source, target, spec, params.spacing),
        MatchingMode::OneToOne => {
            // Madill & Mould: one target per source, the first of its eq. 4 cluster.
            let c = crate::morph::correspond::centroid;
            let (cs, ct) = (c(source), c(target));
            let rs: Vec<Vec3> = source.iter().map(|p| *p - cs).collect();
            let rt: Vec<Vec3> = target.iter().map(|p| *p - ct).collect();
            let os = sorted(&rs, Default::default(), params.spacing);
            let ot = sorted(&rt, Default::default(), params.spacing);
            let mut m = Matching {
                target: vec![Vec3::ZERO; source.len()],
                members: vec![0; source.len()],
                offsets: (0..=source.len() as u32).collect(),
            };
            for (rank, &i) in os.iter().enumerate() {
                let j = ot[cluster(rank, source.len(), target.len()).start];
                m.target[i as usize] = target[j as usize];
                m.members[i as usize] = j;
            }
            m
        }
    }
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
        self.target_density.clear();
        self.target_density.resize(set.len(), 0.0);
        self.target_scale.clear();
        self.target_scale.resize(set.len(), 1.0);
        self.target_set
            .set_points(&set, &vec![Vec3::ZERO; set.len()]);
        set
    }
}
