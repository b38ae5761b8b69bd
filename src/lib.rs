//! mrualign: find and remove the yaw misalignment of a motion sensor (MRU) from multibeam
//! bathymetry, after Yang, Lu, Li & Guo (2010). See DESIGN.md and the README.

pub mod bench;
pub mod cli;
pub mod correct;
pub mod coverage;
pub mod detrend;
pub mod engine;
pub mod estimate;
pub mod geometry;
pub mod groups;
pub mod io;
pub mod joint;
pub mod mounting;
pub mod partial;
pub mod pipeline;
pub mod report;
pub mod screen;
pub mod sim;
pub mod spectrum;
pub mod survey;
pub mod wavelet;
