//! mrualign: find and remove the yaw misalignment of a motion sensor (MRU) from multibeam
//! bathymetry, after Yang, Lu, Li & Guo (2010). This crate is the command line ([`cli`]);
//! the method is the library `mrualign_core` (crates/core), whose modules it re-exports so
//! that `mrualign::estimate` and the rest name the same items. See ARCHITECTURE.md.

// `!(x > 0.0)` rejects NaN along with the value it tests: the comparisons are meant partial.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub use mrualign_core::*;

pub mod cli;
