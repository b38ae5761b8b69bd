//! The `mrualign` command: parses the arguments and hands them to the library.

use clap::Parser;

fn main() -> std::process::ExitCode {
    keep_freed_memory();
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

/// An estimate frees and allocates buffers of tens of MB for every window of every pass. By
/// default glibc gives such blocks back to the kernel (mmap above a threshold, trimming the
/// heap) and every later window faults the same pages in again (measured: 784,000 page
/// faults and 3.1 s for the partial of a 10⁷-beam line; 275,000 and 2.3 s with this). Blocks
/// up to 256 MiB are kept in the heap and reused; larger ones (a whole line) still go back.
/// The cost is resident memory the allocator keeps between windows.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes the allocator's thresholds; called before any thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
    }
}
