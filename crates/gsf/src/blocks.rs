//! A GSF file read in large blocks of whole records, for files too large to hold in memory.
//! Each record is framed and checked by the functions `records::split_records` uses (size
//! word, truncation against the file's length, checksum), so an error names the same file,
//! record, byte offset and field as [`super::read`] does. A block owns its bytes: the
//! streaming correction edits ping records in place in it and writes it out whole.

use super::records::{check_record, frame, Ctx};
use super::{record_id, GsfError};
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// One record of a block.
#[derive(Debug, Clone, Copy)]
pub struct RecordRef {
    /// Position of the record in the file (0-based).
    pub index: usize,
    /// Byte offset of the record in the file.
    pub offset: u64,
    pub id_word: u32,
    /// 8, or 12 with a checksum word.
    pub header_len: usize,
    /// Where the framed record lies in the block's bytes.
    pub start: usize,
    pub len: usize,
}

impl RecordRef {
    pub fn record_id(&self) -> u32 {
        self.id_word & 0x003F_FFFF
    }
    pub fn is_ping(&self) -> bool {
        self.record_id() == record_id::SWATH_BATHYMETRY_PING
    }
    pub fn ctx<'a>(&self, file: &'a str) -> Ctx<'a> {
        Ctx { file, record: self.index, offset: self.offset }
    }
    /// The record's data (after the checksum word, padding included).
    pub fn body<'b>(&self, block: &'b [u8]) -> &'b [u8] {
        &block[self.start + self.header_len..self.start + self.len]
    }
}

/// Whole records, in file order, and the bytes holding them.
#[derive(Debug, Default)]
pub struct Block {
    pub bytes: Vec<u8>,
    pub records: Vec<RecordRef>,
}

/// Which records' checksums a reader verifies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verify {
    All,
    /// All but ping records' (a first pass that does not read the pings' data).
    AllButPings,
}

/// Reads a file block by block.
#[derive(Debug)]
pub struct RecordBlocks {
    file: File,
    name: String,
    file_len: u64,
    /// Bytes read past the last whole record of the previous block, and their file offset.
    carry: Vec<u8>,
    carry_offset: u64,
    next_index: usize,
    block_bytes: usize,
    verify: Verify,
}

impl RecordBlocks {
    /// Opens `path` (named `name` in messages) to read blocks of about `block_bytes`.
    pub fn open(path: &Path, name: &str, block_bytes: usize, verify: Verify) -> Result<RecordBlocks, GsfError> {
        let io = |source| GsfError::Io { file: name.to_string(), source };
        let file = File::open(path).map_err(io)?;
        let file_len = file.metadata().map_err(io)?.len();
        Ok(RecordBlocks {
            file,
            name: name.to_string(),
            file_len,
            carry: Vec::new(),
            carry_offset: 0,
            next_index: 0,
            block_bytes: block_bytes.max(64),
            verify,
        })
    }

    pub fn file_len(&self) -> u64 {
        self.file_len
    }

    /// Appends up to `n` more bytes of the file to `buf`.
    fn read_more(&mut self, buf: &mut Vec<u8>, n: usize) -> Result<(), GsfError> {
        buf.reserve(n);
        let want = n as u64;
        let got = (&mut self.file)
            .take(want)
            .read_to_end(buf)
            .map_err(|source| GsfError::Io { file: self.name.clone(), source })?;
        if (got as u64) < want {
            let source = std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "the file became shorter while read");
            return Err(GsfError::Io { file: self.name.clone(), source });
        }
        Ok(())
    }

    /// The next block: at least one whole record, in `reuse`'s allocation where given; None
    /// at the end of the file.
    pub fn next_block(
        &mut self,
        warnings: &mut Vec<String>,
        reuse: Option<Vec<u8>>,
    ) -> Result<Option<Block>, GsfError> {
        let base = self.carry_offset;
        if base >= self.file_len {
            return Ok(None);
        }
        let mut buf = reuse.unwrap_or_default();
        buf.clear();
        buf.append(&mut self.carry);
        let (file_len, name) = (self.file_len, self.name.clone());
        let unread = move |buf: &Vec<u8>| file_len - base - buf.len() as u64;
        let fill = (self.block_bytes.saturating_sub(buf.len()) as u64).min(unread(&buf)) as usize;
        self.read_more(&mut buf, fill)?;
        let mut records = Vec::new();
        let mut pos = 0usize;
        while pos < buf.len() {
            let offset = base + pos as u64;
            let left = (file_len - offset) as usize;
            let ctx = Ctx { file: &name, record: self.next_index, offset };
            let head = buf.len() - pos;
            if head < left.min(12) {
                if !records.is_empty() {
                    break;
                }
                let more = (left.min(12) - head) as u64;
                let n = more.min(unread(&buf)) as usize;
                self.read_more(&mut buf, n)?;
                continue;
            }
            let f = frame(&buf[pos..], left, &ctx)?;
            if pos + f.total > buf.len() {
                if !records.is_empty() {
                    break;
                }
                let more = (pos + f.total - buf.len()) as u64;
                let n = more.min(unread(&buf)) as usize;
                self.read_more(&mut buf, n)?;
                continue;
            }
            let is_ping = f.id_word & 0x003F_FFFF == record_id::SWATH_BATHYMETRY_PING;
            let verify = self.verify == Verify::All || !is_ping;
            check_record(&buf[pos..pos + f.total], &f, &ctx, verify, warnings)?;
            records.push(RecordRef {
                index: self.next_index,
                offset,
                id_word: f.id_word,
                header_len: f.header_len,
                start: pos,
                len: f.total,
            });
            self.next_index += 1;
            pos += f.total;
        }
        self.carry.extend_from_slice(&buf[pos..]);
        buf.truncate(pos);
        self.carry_offset = base + pos as u64;
        Ok(Some(Block { bytes: buf, records }))
    }
}
