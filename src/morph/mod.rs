//! Morph control, shape side: shapes, their voxelization into control particles (§1.2),
//! the inside test that survives imperfect meshes, the correspondence (§1.3.1, eq. 4) and
//! the morph mover (§1.3.2).

pub mod correspond;
pub mod mover;
pub mod shape;
pub mod tessellate;
pub mod voxelize;
pub mod winding;
