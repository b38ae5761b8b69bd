//! mrualign: find and remove the yaw misalignment of a motion sensor (MRU) from multibeam
//! bathymetry, after Yang, Lu, Li & Guo (2010). See ARCHITECTURE.md and the README (at the repository root).

// `!(x > 0.0)` rejects NaN along with the value it tests: the comparisons are meant partial.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// The numeric kernels index several arrays with one index, as the equations write them.
#![allow(clippy::needless_range_loop)]

pub mod bench;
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
