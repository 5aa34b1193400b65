//! Particle data as struct-of-arrays resources. There is no entity per particle: each
//! particle set is one resource holding one `Vec` per quantity, all of equal length and
//! indexed by particle slot. Slots are permuted by cell order during the neighbour-grid
//! stage; [`FluidParticles::id`] keeps each particle's original index.

use bevy::prelude::Resource;
use glam::Vec3;

/// The fluid particles (SI units), a struct-of-arrays resource: read it from any system,
/// e.g. to draw the fluid or to attach effects.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_fluid_morph::prelude::*;
///
/// fn centre(fluid: Res<FluidParticles>) -> Vec3 {
///     fluid.position.iter().copied().sum::<Vec3>() / fluid.len().max(1) as f32
/// }
/// let mut world = World::new();
/// world.insert_resource(FluidParticles::from_positions(
///     vec![Vec3::ZERO, Vec3::X],
///     vec![Vec3::ZERO; 2],
/// ));
/// assert_eq!(world.run_system_cached(centre).unwrap(), Vec3::new(0.5, 0.0, 0.0));
/// ```
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct FluidParticles {
    /// Position (m).
    pub position: Vec<Vec3>,
    /// Velocity (m/s).
    pub velocity: Vec<Vec3>,
    /// Non-pressure acceleration of the current step (m/s^2): gravity, viscosity and
    /// control. Pressure is applied by the solver directly.
    pub acceleration: Vec<Vec3>,
    /// Density at the start of the step (kg/m^3).
    pub density: Vec<f32>,
    /// Pressure of the last step (Pa). WCSPH: from the equation of state. DFSPH: the
    /// pressure its constant-density solve applied (`kappa rho^2 / rho_0`).
    pub pressure: Vec<f32>,
    /// Stable particle identifier: the particle's index when the scene was built.
    pub id: Vec<u32>,
}

impl FluidParticles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Particles at `positions` with `velocities`, other quantities zero.
    pub fn from_positions(position: Vec<Vec3>, velocity: Vec<Vec3>) -> Self {
        let n = position.len();
        assert_eq!(velocity.len(), n);
        Self {
            position,
            velocity,
            acceleration: vec![Vec3::ZERO; n],
            density: vec![0.0; n],
            pressure: vec![0.0; n],
            id: (0..n as u32).collect(),
        }
    }

    /// Bytes held by the arrays (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.position.capacity() + self.velocity.capacity() + self.acceleration.capacity()) * 12
            + (self.density.capacity() + self.pressure.capacity() + self.id.capacity()) * 4
    }
}

/// Control particles (used by the morph control; empty in scenes without control).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ControlParticles {
    /// Position (m).
    pub position: Vec<Vec3>,
    /// Velocity (m/s).
    pub velocity: Vec<Vec3>,
}

/// Source control particles: voxelized from the source shape, they move to their targets.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct SourceControlParticles(pub ControlParticles);

/// Target control particles: voxelized from the target shape, static.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct TargetControlParticles(pub ControlParticles);

/// The static boundary: particles (Akinci et al. 2012) sampling the container and obstacle
/// surfaces, sorted by cell, with their own grid, or implicit walls (Koschier & Bender
/// 2017 density maps), as the scene's `boundary` says.
#[derive(Resource, Debug, Clone, Default)]
pub struct BoundaryParticles {
    /// Position (m).
    pub position: Vec<Vec3>,
    /// Effective volume `V_b = 1 / sum_k W(x_b - x_k)` over boundary neighbours (m^3);
    /// the particle's mass contribution is `rho_0 V_b` (Akinci's `Psi_b`).
    pub volume: Vec<f32>,
    /// Grid over the boundary particles, built once.
    pub grid: crate::grid::NeighbourGrid,
    /// The implicit walls (`boundary: (method: DensityMap)`; empty for Akinci's particles).
    pub walls: crate::boundary::DensityMap,
}
