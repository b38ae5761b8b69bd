//! The integration tests, one binary (linking the library and wgpu once instead of once per
//! file). Each module is a subject; `common` holds what they share. The fuzz harness is a
//! binary of its own (`tests/fuzz.rs`): it counts every allocation through a global allocator.

mod common;

mod cli;
mod gpu_parity;
mod gsf_correct;
mod gsf_errors;
mod gsf_inject;
mod gsf_libgsf;
mod gsf_stream;
mod gsf_stream_correct;
mod gsf_survey;
mod joint;
mod kongsberg;
mod layers;
mod recovery;
mod report_chromium;
mod report_files;
mod report_gdal;
mod report_stripes;
mod robust;
mod spectrum_numpy;
mod survey_memory;
mod trust;
mod wavelet_pywt;
mod windows;
