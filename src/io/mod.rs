//! Output files: binary PLY frames and the metrics CSV.

pub mod metrics_csv;
pub mod ply;
