//! The `mrualign` command: parses the arguments and hands them to the library.

use clap::Parser;

fn main() -> std::process::ExitCode {
    return_freed_memory();
    let cli = mrualign::cli::Cli::parse();
    match mrualign::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A closed pipe (`mrualign … | head`) is not an error.
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return std::process::ExitCode::SUCCESS;
            }
            eprintln!("mrualign: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// An estimate allocates and frees buffers of megabytes for every window of every line.
/// glibc raises its mmap threshold each time such a block is freed (up to 32 MiB), after
/// which those buffers come from the heap, which fragments and keeps what it held: the peak
/// then grew with the number of lines (tests/survey_memory.rs). A fixed threshold of 1 MiB
/// keeps the buffers mmapped and gives them back whole when they are freed.
fn return_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator threshold; called before any other thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 20);
    }
}
