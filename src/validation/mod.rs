//! Validation against experiments: the cases, their data, and how a simulation is measured
//! against them. Reachable from the command line as `fluid-morph validate`.

pub mod hydrostatic;
pub mod martin_moyce;
