//! Morph control, force side: the control energy terms (§1.4.1, eq. 5-15), the energy
//! transfer between source and target control particles (§1.4.2, eq. 16), the scene's
//! description of them with the paper's presets and the runtime state. The systems of the
//! `ControlEnergy`, `TransferBlend` and `MorphMover` stages are in [`crate::systems`].

pub mod energy;
pub mod spec;
pub mod state;
pub mod transfer;
