//! The library behind the `tessera` binary: each subcommand's implementation, so that the
//! self-checking integration programs can run the real pipeline in-process.

pub mod backends;
pub mod cli;
pub mod demo;
pub mod display_cmd;
pub mod job;
pub mod launch;
pub mod lod;
pub mod meshcmd;
pub mod output;
pub mod panel_link;
pub mod partcmd;
pub mod progress;
pub mod render;
pub mod saved;
pub mod scene_setup;
pub mod stats;
pub mod wall;
