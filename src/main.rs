//! The `mrualign` command: parses the arguments and hands them to the library.

use clap::Parser;

fn main() -> std::process::ExitCode {
    return_freed_memory();
    // Stopped by SIGINT, SIGTERM or SIGHUP: no temporary file is left beside an output.
    let _ = ctrlc::set_handler(|| {
        mrualign::io::remove_temporaries();
        std::process::exit(130);
    });
    let cli = mrualign::cli::Cli::parse();
    let result = mrualign::cli::run(cli);
    for p in mrualign::io::take_stale_removed() {
        eprintln!("mrualign: warning: {}: removed, a temporary file left by a run that was killed", p.display());
    }
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A closed pipe (`mrualign … | head`) is not an error.
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return std::process::ExitCode::SUCCESS;
            }
            eprintln!("mrualign: error: {}", message(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line: a cause whose words the message already holds (an
/// I/O error quoted by the error around it) is not said twice; control characters are
/// escaped and the line is held to [`MAX_MESSAGE_CHARS`] characters, whatever a file put in it.
fn message(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text = format!("{text}: {c}");
        }
    }
    mrualign::io::shorten_to(&text, MAX_MESSAGE_CHARS)
}

/// The longest error line.
const MAX_MESSAGE_CHARS: usize = 600;

/// An estimate allocates and frees buffers of megabytes for every window of every line.
/// glibc raises its mmap threshold each time such a block is freed (up to 32 MiB), after
/// which those buffers come from the heap, which fragments and keeps what it held: the peak
/// then grew with the number of lines (tests/suite/survey_memory.rs). A fixed threshold of 1 MiB
/// keeps the buffers mmapped and gives them back whole when they are freed.
///
/// A fixed mmap threshold also leaves the trim threshold at 128 KiB, so the heap gave its
/// top back after nearly every window's temporaries (the wavelet's bands, the read's
/// spans) and took the pages again at the next: 384 k page faults in an estimate of a
/// 9.5 M-beam line. Keeping up to 32 MiB at the top: 230 k, 0.86 → 0.54 s of system time,
/// 2.35 → 2.25 s in all, the same peak (a bound, whatever the number of lines).
fn return_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator thresholds; called before any other thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 32 << 20);
    }
}
