//! Writing a large output past the page cache (Linux's `O_DIRECT`), for outputs that are
//! synced before their rename anyway (`write_atomic_with`). Written through the page cache,
//! every byte is copied into a dirty page that the kernel's writeback must then allocate and
//! submit, on the same cores as the work, while the writer's `write` calls wait on the
//! allocation that writeback holds. Written direct, the bytes go from one aligned buffer to
//! the disk: on a 515 MB correction the writer's CPU went from 151 to 78 ms and the cores'
//! idle time from 29% to 14% (`perf sched`), the whole run from 0.645 to 0.577 s (medians of
//! seven).
//!
//! Written by hand: it is a few dozen lines over `fcntl` and `write`, and what matters is the
//! fallback, which no crate offers in this form. Where the file system refuses direct I/O
//! (tmpfs, some network file systems) or a direct write is refused or cut short, the writer
//! goes on through the page cache from where it was, so the output is the same bytes either
//! way. The tail (the last bytes short of a whole stage) is always written through the page
//! cache, as direct writes need whole aligned blocks.

use std::fs::File;
use std::io::{self, Write};

/// Bytes of one direct write (a multiple of any block size a disk has).
const STAGE_BYTES: usize = 4 << 20;

/// The alignment of the stage's start, and of every file offset a direct write starts at.
const ALIGN: usize = 4096;

/// Bytes per `write` call through the page cache. Measured on Linux 6.18 (ext4, page
/// cache): 515 MB written in calls of 64 KiB to 512 KiB took 0.17–0.2 s of system time, in
/// calls of 1 MiB or 8 MiB 0.9–1.2 s.
const BUFFERED_WRITE_BYTES: usize = 256 << 10;

/// Appends to a file from its current position, direct where the file system allows.
pub struct StagedWriter<'f> {
    file: &'f File,
    /// Room for a stage and its alignment; `stage_at` is where the aligned stage starts.
    room: Vec<u8>,
    stage_at: usize,
    filled: usize,
    direct: bool,
}

impl<'f> StagedWriter<'f> {
    /// A writer for `file`, which must be positioned at a multiple of 4096 bytes (its start,
    /// for a new output), direct if the file system takes it.
    pub fn new(file: &'f File) -> Self {
        let mut w = Self::buffered(file);
        if set_direct(file, true).is_ok() {
            w.room = vec![0u8; STAGE_BYTES + ALIGN];
            w.stage_at = w.room.as_ptr().align_offset(ALIGN);
            w.direct = true;
        }
        w
    }

    /// A writer that goes through the page cache only.
    pub fn buffered(file: &'f File) -> Self {
        StagedWriter { file, room: Vec::new(), stage_at: 0, filled: 0, direct: false }
    }

    /// Whether bytes go past the page cache (until the writer falls back).
    pub fn is_direct(&self) -> bool {
        self.direct
    }

    /// Appends `bytes`.
    pub fn write(&mut self, mut bytes: &[u8]) -> io::Result<()> {
        while self.direct && !bytes.is_empty() {
            let n = (STAGE_BYTES - self.filled).min(bytes.len());
            let at = self.stage_at + self.filled;
            self.room[at..at + n].copy_from_slice(&bytes[..n]);
            self.filled += n;
            bytes = &bytes[n..];
            if self.filled == STAGE_BYTES {
                self.write_stage()?;
            }
        }
        write_buffered(self.file, bytes)
    }

    /// Writes what is staged, direct; where the file system refuses or cuts the write short,
    /// falls back to the page cache for it and all that follows.
    fn write_stage(&mut self) -> io::Result<()> {
        let stage = &self.room[self.stage_at..self.stage_at + self.filled];
        let written = match (&*self.file).write(stage) {
            Ok(n) => n,
            Err(e) if e.raw_os_error() == Some(libc::EINVAL) => 0,
            Err(e) => return Err(e),
        };
        if written < stage.len() {
            return self.fall_back(written);
        }
        self.filled = 0;
        Ok(())
    }

    /// Goes on through the page cache, starting with what is staged from byte `done` on
    /// (those before it are written).
    fn fall_back(&mut self, done: usize) -> io::Result<()> {
        if self.direct {
            self.direct = false;
            set_direct(self.file, false)?;
        }
        let staged = &self.room[self.stage_at + done..self.stage_at + self.filled];
        self.filled = 0;
        write_buffered(self.file, staged)
    }

    /// Writes what is staged (through the page cache) and leaves the file as it was opened.
    pub fn finish(mut self) -> io::Result<()> {
        self.fall_back(0)
    }
}

impl Drop for StagedWriter<'_> {
    /// A writer dropped on an error leaves the file without `O_DIRECT`.
    fn drop(&mut self) {
        if self.direct {
            let _ = set_direct(self.file, false);
        }
    }
}

/// `write_all` through the page cache in calls of [`BUFFERED_WRITE_BYTES`].
fn write_buffered(mut file: &File, bytes: &[u8]) -> io::Result<()> {
    bytes.chunks(BUFFERED_WRITE_BYTES).try_for_each(|piece| file.write_all(piece))
}

/// Sets or clears `O_DIRECT` on `file`; an error where the platform or file system has none.
#[cfg(target_os = "linux")]
fn set_direct(file: &File, on: bool) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    let fd = file.as_raw_fd();
    // SAFETY: fcntl on a descriptor the File owns, with flag arguments only.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 {
        return Err(io::Error::last_os_error());
    }
    let new = if on { flags | libc::O_DIRECT } else { flags & !libc::O_DIRECT };
    // SAFETY: as above.
    if unsafe { libc::fcntl(fd, libc::F_SETFL, new) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

#[cfg(not(target_os = "linux"))]
fn set_direct(_file: &File, _on: bool) -> io::Result<()> {
    Err(io::Error::new(io::ErrorKind::Unsupported, "no direct I/O here"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes that differ from offset to offset, and pieces of uneven sizes that add up to
    /// several stages and a tail.
    fn content_and_pieces() -> (Vec<u8>, Vec<usize>) {
        let total = 3 * STAGE_BYTES + 12_345;
        let bytes: Vec<u8> = (0..total).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
        let mut pieces = Vec::new();
        let (mut left, mut k) = (total, 1usize);
        while left > 0 {
            let n = ((k * 7919) % 700_001 + 1).min(left);
            pieces.push(n);
            left -= n;
            k += 1;
        }
        (bytes, pieces)
    }

    fn write_through(dir: &std::path::Path, fall_back_at: Option<usize>) -> (Vec<u8>, Vec<u8>, bool) {
        let (bytes, pieces) = content_and_pieces();
        let path = dir.join("staged.bin");
        let file = File::create(&path).unwrap();
        let mut w = StagedWriter::new(&file);
        let was_direct = w.is_direct();
        let mut at = 0;
        for (k, n) in pieces.iter().enumerate() {
            if Some(k) == fall_back_at {
                w.fall_back(0).unwrap();
            }
            w.write(&bytes[at..at + n]).unwrap();
            at += n;
        }
        w.finish().unwrap();
        drop(file);
        (std::fs::read(&path).unwrap(), bytes, was_direct)
    }

    #[test]
    fn the_file_holds_the_bytes_written_direct_or_not() {
        let dir = tempfile::tempdir().unwrap();
        let (got, want, _) = write_through(dir.path(), None);
        assert_eq!(got.len(), want.len());
        assert!(got == want, "the bytes differ");
    }

    #[test]
    fn falling_back_mid_stage_loses_and_repeats_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let (got, want, _) = write_through(dir.path(), Some(40));
        assert_eq!(got.len(), want.len());
        assert!(got == want, "the bytes differ");
    }

    #[test]
    fn a_file_system_without_direct_io_gets_the_same_bytes() {
        // tmpfs refuses O_DIRECT on some kernels and takes it on others: both must hold.
        let shm = std::path::Path::new("/dev/shm");
        let dir = if shm.is_dir() { tempfile::tempdir_in(shm) } else { tempfile::tempdir() }.unwrap();
        let (got, want, _) = write_through(dir.path(), None);
        assert!(got == want, "the bytes differ");
    }

    #[test]
    fn a_buffered_writer_stays_buffered() {
        let dir = tempfile::tempdir().unwrap();
        let file = File::create(dir.path().join("b.bin")).unwrap();
        let mut w = StagedWriter::buffered(&file);
        w.write(b"abc").unwrap();
        assert!(!w.is_direct());
        w.finish().unwrap();
        assert_eq!(std::fs::read(dir.path().join("b.bin")).unwrap(), b"abc");
    }
}
