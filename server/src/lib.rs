//! The sealdem command line and service: `scene`, `validate`, `bench`, `run`, `presets`,
//! `analytic`, `calibrate`, `compare`, `stability`, and `serve` (the HTTP API and job workers).

pub mod analytic_cmd;
pub mod bench;
pub mod cli;
pub mod plot;
#[cfg(feature = "recording")]
pub mod recording;
pub mod run_cmd;
pub mod scene_cmd;
pub mod serve;
pub mod stability_cmd;
pub mod study_cmd;
pub mod validate;
