//! Hostile input, in process: a deterministic corpus of mutants of the real GSF and Kongsberg
//! (.kmall, .all) files in ../shared/data, of a simulated line in the text format and of a
//! partial file, each run
//! through `dump`, `estimate`, `correct` and `merge` as the command line runs them.  For every
//! mutant: no panic, the input byte for byte as it was, no temporary file left, a failed run
//! leaves what stood at its output path, an error names the file, and the memory the run held
//! at its peak stays within what its original needed (below).
//!
//! The mutations are those that real files and careless tools make: bits flipped, runs of
//! 0x00 or 0xFF (unwritten sectors, fill), truncations (a copy cut short), a record's size or
//! identifier altered, records removed, duplicated or swapped (a bad splice), the largest and
//! smallest values of 2- and 4-byte fields written into a record (GSF's fill values), cells of
//! the text format replaced by what its parser must refuse or survive, and in a partial file
//! numbers, array lengths and types changed.  They come from a seeded SplitMix64 generator
//! written here (eight lines): the corpus is the same on every run, so a failure is a named
//! mutant that fails again; proptest's shrinking serves properties, not a file corpus.
//!
//! `MRUALIGN_FUZZ_MUTANTS=N` sets the mutants per original (default 200, what runs in the
//! suite in well under a minute on a 2-core machine) and `MRUALIGN_FUZZ_SEED` the seed, for a
//! longer run on a benchmark machine: `MRUALIGN_FUZZ_MUTANTS=20000 cargo test --release --test
//! fuzz`.  `MRUALIGN_FUZZ_VERBOSE=1` names each mutant before it runs (for a run that aborts).
//!
//! **Memory.** A counting global allocator holds the bytes live at any moment and their peak
//! while a mutant runs (the tests of this binary take a lock: one mutant at a time).  A mutant
//! holds no more data than its original with one record doubled, so its run may keep at most
//! twice what the original's run kept at its peak, plus 8 MiB for buffers whose size does not
//! follow the data (the JSON writer, the thread pool).  An allocation that size bound alone
//! would refuse (a count read from a field and trusted) is what this catches.

use std::alloc::{GlobalAlloc, Layout, System};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use clap::Parser;

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let live = LIVE.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
                PEAK.fetch_max(live, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// One mutant at a time: the allocator's peak is one run's.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// SplitMix64 (Steele, Lea & Flood 2014): a seeded, portable sequence.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in 0..n (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn mutants_per_original() -> usize {
    std::env::var("MRUALIGN_FUZZ_MUTANTS").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

fn seed() -> u64 {
    std::env::var("MRUALIGN_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(2010)
}

fn verbose() -> bool {
    std::env::var_os("MRUALIGN_FUZZ_VERBOSE").is_some()
}

// ---------------------------------------------------------------------------------------------
// Mutations

/// The records of a GSF file: (offset, length including the 8-byte header and padding).
/// Stops at the first record whose size does not fit.
fn gsf_records(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut at = 0usize;
    while at + 8 <= bytes.len() {
        let size = u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        let id = u32::from_be_bytes(bytes[at + 4..at + 8].try_into().unwrap());
        let checksum = if id & 0x8000_0000 != 0 { 4 } else { 0 };
        let len = (8 + checksum + size).div_ceil(4) * 4;
        if at + len > bytes.len() {
            break;
        }
        out.push((at, len));
        at += len;
    }
    out
}

/// The largest and smallest values of 1-, 2- and 4-byte fields, big-endian as GSF writes
/// them, and the small counts a reader must not trust.
const EXTREMES: &[&[u8]] = &[
    &[0x7F, 0xFF],
    &[0x80, 0x00],
    &[0xFF, 0xFF],
    &[0x00, 0x00],
    &[0x7F, 0xFF, 0xFF, 0xFF],
    &[0x80, 0x00, 0x00, 0x00],
    &[0xFF, 0xFF, 0xFF, 0xFF],
    &[0x00, 0x00, 0x00, 0x00],
    &[0x00, 0x00, 0x00, 0x01],
    &[0xFF],
    &[0x00],
];

/// What any file meets, whatever its format: `kind` 0 bits flipped, 1 a run of 0x00 or
/// 0xFF (an unwritten sector, fill), 2 a copy cut short.
fn damage(mut b: Vec<u8>, kind: usize, rng: &mut Rng) -> (Vec<u8>, String) {
    match kind {
        0 => {
            let n = 1 + rng.below(8);
            for _ in 0..n {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            (b, format!("{n} bits flipped"))
        }
        1 => {
            let fill = if rng.below(2) == 0 { 0x00 } else { 0xFF };
            let at = rng.below(b.len());
            let n = (1 + rng.below(256)).min(b.len() - at);
            b[at..at + n].fill(fill);
            (b, format!("{n} bytes of {fill:#04x} at {at}"))
        }
        _ => {
            let at = rng.below(b.len());
            b.truncate(at);
            (b, format!("cut at {at}"))
        }
    }
}

/// What a bad splice does to a file of framed `units` ((offset, length) each, a record or a
/// datagram): `kind` 0 one removed, 1 one doubled, 2 two swapped.
fn rearrange(original: &[u8], units: &[(usize, usize)], kind: usize, unit: &str, rng: &mut Rng) -> (Vec<u8>, String) {
    let mut pick = || units[rng.below(units.len())];
    match kind {
        0 => {
            let (at, len) = pick();
            let mut b = original.to_vec();
            b.drain(at..at + len);
            (b, format!("{unit} at {at} removed"))
        }
        1 => {
            let (at, len) = pick();
            let mut b = original.to_vec();
            b.splice(at..at, original[at..at + len].iter().copied());
            (b, format!("{unit} at {at} doubled"))
        }
        _ => {
            let (a, la) = pick();
            let (c, lc) = pick();
            let ((first, lf), (second, ls)) = if a <= c { ((a, la), (c, lc)) } else { ((c, lc), (a, la)) };
            if first + lf > second {
                return (original.to_vec(), "unchanged".into());
            }
            let mut out = original[..first].to_vec();
            out.extend_from_slice(&original[second..second + ls]);
            out.extend_from_slice(&original[first + lf..second]);
            out.extend_from_slice(&original[first..first + lf]);
            out.extend_from_slice(&original[second + ls..]);
            (out, format!("{unit}s at {first} and {second} swapped"))
        }
    }
}

fn mutate_gsf(original: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    let mut b = original.to_vec();
    let records = gsf_records(original);
    let rec = |rng: &mut Rng| records[rng.below(records.len())];
    match rng.below(10) {
        k @ 0..=2 => damage(b, k, rng),
        3 => {
            let (at, _) = rec(rng);
            let size: u32 = match rng.below(6) {
                0 => 0,
                1 => 1 + rng.below(16) as u32,
                2 => u32::MAX,
                3 => 0x7FFF_FFFF,
                4 => (b.len() as u32).wrapping_mul(2),
                _ => u32::from_be_bytes(b[at..at + 4].try_into().unwrap())
                    .wrapping_add(rng.below(9) as u32)
                    .wrapping_sub(4),
            };
            b[at..at + 4].copy_from_slice(&size.to_be_bytes());
            (b, format!("record at {at}: size {size}"))
        }
        4 => {
            let (at, _) = rec(rng);
            let id: u32 = match rng.below(4) {
                0 => rng.below(16) as u32,
                1 => 0x8000_0000 | rng.below(16) as u32,
                2 => u32::MAX,
                _ => u32::from_be_bytes(b[at + 4..at + 8].try_into().unwrap()) ^ 0x8000_0000,
            };
            b[at + 4..at + 8].copy_from_slice(&id.to_be_bytes());
            (b, format!("record at {at}: identifier {id:#x}"))
        }
        k @ 5..=7 => rearrange(original, &records, k - 5, "record", rng),
        _ => {
            // Extreme values at even offsets within a record's data: fill values, counts and
            // scale factors at their limits.
            let n = 1 + rng.below(4);
            let mut said = Vec::new();
            for _ in 0..n {
                let (at, len) = rec(rng);
                if len <= 12 {
                    continue;
                }
                let v = EXTREMES[rng.below(EXTREMES.len())];
                let off = at + 8 + (rng.below(len - 8 - v.len()) & !1);
                b[off..off + v.len()].copy_from_slice(v);
                said.push(format!("{v:02x?} at {off}"));
            }
            (b, said.join(", "))
        }
    }
}

/// What a cell of the text format may hold that its parser must refuse or survive.
const CELLS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "-5",
    "1e4",
    "1e9",
    "",
    " ",
    "abc",
    "18446744073709551616",
    "-9223372036854775809",
    "0x10",
    "1,2",
    "\u{feff}1",
    "1e",
    "--1",
    "327.67",
    "-327.68",
];

fn mutate_text(original: &str, rng: &mut Rng) -> (Vec<u8>, String) {
    let mut lines: Vec<String> = original.split('\n').map(str::to_owned).collect();
    let header = lines.iter().position(|l| !l.starts_with('#')).unwrap_or(0);
    let row = |rng: &mut Rng, lines: &Vec<String>| header + 1 + rng.below(lines.len() - header - 2);
    match rng.below(9) {
        0 | 1 => {
            let n = 1 + rng.below(3);
            let mut said = Vec::new();
            for _ in 0..n {
                let r = row(rng, &lines);
                let mut cells: Vec<String> = lines[r].split(',').map(str::to_owned).collect();
                let c = rng.below(cells.len());
                let v = CELLS[rng.below(CELLS.len())];
                cells[c] = v.to_owned();
                lines[r] = cells.join(",");
                said.push(format!("line {} cell {c} = {v:?}", r + 1));
            }
            (lines.join("\n").into_bytes(), said.join(", "))
        }
        2 => {
            let r = row(rng, &lines);
            lines.remove(r);
            (lines.join("\n").into_bytes(), format!("line {} removed", r + 1))
        }
        3 => {
            let r = row(rng, &lines);
            let copy = lines[r].clone();
            let to = row(rng, &lines);
            lines.insert(to, copy);
            (lines.join("\n").into_bytes(), format!("line {} copied to {}", r + 1, to + 1))
        }
        4 => {
            let r = row(rng, &lines);
            let mut cells: Vec<&str> = lines[r].split(',').collect();
            let said = if rng.below(2) == 0 {
                cells.pop();
                "a cell fewer"
            } else {
                cells.push("1");
                "a cell more"
            };
            lines[r] = cells.join(",");
            (lines.join("\n").into_bytes(), format!("line {}: {said}", r + 1))
        }
        5 => {
            // The header or the metadata.
            let meta = [
                "# mrualign line v2",
                "# applied_mru_heading_deg: nan",
                "# applied_mru_heading_deg: 1e308",
                "# applied_mru_heading_deg: ",
                "# lever_arm_m: 1,2",
                "# lever_arm_m: 1e308,0,0",
                "# lever_arm_m: nan,0,0",
                "# name: \u{1b}[31m",
            ];
            let m = meta[rng.below(meta.len())];
            if rng.below(2) == 0 {
                lines.insert(0, m.to_owned());
                (lines.join("\n").into_bytes(), format!("metadata {m:?}"))
            } else {
                let mut cols: Vec<String> = lines[header].split(',').map(str::to_owned).collect();
                let c = rng.below(cols.len());
                let said = match rng.below(3) {
                    0 => {
                        let name = cols.remove(c);
                        format!("column {name} removed from the header")
                    }
                    1 => {
                        let copy = cols[c].clone();
                        cols.push(copy.clone());
                        format!("column {copy} twice")
                    }
                    _ => {
                        cols[c] = "depth".into();
                        format!("column {c} renamed")
                    }
                };
                lines[header] = cols.join(",");
                (lines.join("\n").into_bytes(), said)
            }
        }
        6 => {
            let mut b = original.as_bytes().to_vec();
            let at = rng.below(b.len());
            b.truncate(at);
            (b, format!("cut at {at}"))
        }
        7 => {
            let mut b = original.as_bytes().to_vec();
            let n = 1 + rng.below(8);
            for _ in 0..n {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            (b, format!("{n} bits flipped"))
        }
        _ => {
            // Two rows of different pings swapped: a ping that reappears.
            let a = row(rng, &lines);
            let c = row(rng, &lines);
            lines.swap(a, c);
            (lines.join("\n").into_bytes(), format!("lines {} and {} swapped", a + 1, c + 1))
        }
    }
}

/// Numbers a partial file's reader must check before it trusts them.
const NUMBERS: &[f64] = &[0.0, -1.0, 0.5, 1e18, 1e308, -1e308, 18446744073709551615.0, 1e-9, -0.0, 2.0, 3.0];

fn json_nodes(v: &serde_json::Value, path: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    out.push(path.clone());
    match v {
        serde_json::Value::Array(a) => {
            // A long numeric array's elements are alike: a few stand for all.
            let step = (a.len() / 4).max(1);
            for i in (0..a.len()).step_by(step) {
                path.push(i);
                json_nodes(&a[i], path, out);
                path.pop();
            }
        }
        serde_json::Value::Object(o) => {
            for (i, (_, x)) in o.iter().enumerate() {
                path.push(i);
                json_nodes(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn json_at<'a>(v: &'a mut serde_json::Value, path: &[usize]) -> (&'a mut serde_json::Value, String) {
    let mut v = v;
    let mut name = String::new();
    for &i in path {
        match v {
            serde_json::Value::Array(a) => {
                name.push_str(&format!("[{i}]"));
                v = &mut a[i];
            }
            serde_json::Value::Object(o) => {
                let (k, x) = o.iter_mut().nth(i).unwrap();
                name.push('.');
                name.push_str(k);
                v = x;
            }
            _ => unreachable!(),
        }
    }
    (v, name)
}

fn mutate_partial(original: &str, rng: &mut Rng) -> (Vec<u8>, String) {
    if rng.below(8) == 0 {
        let mut b = original.as_bytes().to_vec();
        let at = rng.below(b.len());
        b.truncate(at);
        return (b, format!("cut at {at}"));
    }
    let mut value: serde_json::Value = serde_json::from_str(original).unwrap();
    let mut nodes = Vec::new();
    json_nodes(&value, &mut Vec::new(), &mut nodes);
    let path = &nodes[1 + rng.below(nodes.len() - 1)];
    let (node, name) = json_at(&mut value, path);
    let said = match node {
        serde_json::Value::Number(_) => {
            let x = NUMBERS[rng.below(NUMBERS.len())];
            *node = match rng.below(5) {
                0 => serde_json::Value::Null,
                1 => serde_json::Value::String("1".into()),
                _ => serde_json::json!(x),
            };
            format!("{name} = {node}")
        }
        serde_json::Value::Array(a) => {
            let said = match rng.below(4) {
                0 => {
                    a.pop();
                    "an element fewer"
                }
                1 => {
                    if let Some(x) = a.first().cloned() {
                        a.push(x);
                    }
                    "an element more"
                }
                2 => {
                    a.clear();
                    "empty"
                }
                _ => {
                    let n = a.len() / 2;
                    a.truncate(n);
                    "halved"
                }
            };
            format!("{name}: {said}")
        }
        serde_json::Value::String(s) => {
            *s = ["", "1", "0", "x".repeat(10_000).as_str()][rng.below(4)].to_owned();
            format!("{name} = a string of {}", s.len())
        }
        serde_json::Value::Object(o) => {
            if rng.below(2) == 0 && !o.is_empty() {
                let k = o.keys().nth(rng.below(o.len())).unwrap().clone();
                o.remove(&k);
                format!("{name}.{k} removed")
            } else {
                o.insert("unexpected".into(), serde_json::json!(1));
                format!("{name}: a key more")
            }
        }
        other => {
            *other = serde_json::json!(1e18);
            format!("{name} = 1e18")
        }
    };
    (serde_json::to_vec(&value).unwrap(), said)
}

// ---------------------------------------------------------------------------------------------
// Running

/// What one run did.
struct Ran {
    result: Result<(), String>,
    peak_bytes: usize,
}

fn run(args: &[&str]) -> Ran {
    // Thousands of runs: their results go to their files, not to the test's output.
    mrualign::cli::set_quiet(true);
    let cli = match mrualign::cli::Cli::try_parse_from(std::iter::once("mrualign").chain(args.iter().copied())) {
        Ok(c) => c,
        Err(e) => panic!("the harness's own arguments {args:?} do not parse: {e}"),
    };
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| mrualign::cli::run(cli)));
    let peak_bytes = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    let result = match caught {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(format!("{e:#}")),
        Err(p) => {
            let what = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
            panic!("mrualign {args:?} panicked: {}", what.unwrap_or_default());
        }
    };
    Ran { result, peak_bytes }
}

/// A folder of its own for one test, emptied first.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mrualign-fuzz-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

const SENTINEL: &[u8] = b"what stood here before the run\n";

/// A command to run on every mutant: its arguments (`{in}` the mutant, `{out}` its output)
/// and the output it writes.
struct Command {
    name: &'static str,
    args: &'static [&'static str],
}

/// Runs `command` on `input` as the file at `dir/name`, with the checks every run must pass;
/// returns the run's peak.
fn check_run(dir: &Path, name: &str, input: &[u8], command: &Command, extra: &[&Path], label: &str) -> Ran {
    let input_path = dir.join(name);
    fs::write(&input_path, input).unwrap();
    // `correct` writes the input's format, `correct-gsf` GSF, the others JSON.
    let ext = match command.name {
        "correct" => Path::new(name).extension().unwrap().to_str().unwrap(),
        "correct-gsf" => "gsf",
        _ => "json",
    };
    let out_path = dir.join(format!("out-{}.{ext}", command.name));
    fs::write(&out_path, SENTINEL).unwrap();
    let ip = input_path.to_str().unwrap().to_owned();
    let op = out_path.to_str().unwrap().to_owned();
    let mut args: Vec<String> = command.args.iter().map(|a| a.replace("{in}", &ip).replace("{out}", &op)).collect();
    for e in extra {
        args.insert(1, e.to_str().unwrap().to_owned());
    }
    if verbose() {
        eprintln!("fuzz: {label}: {args:?}");
    }
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let ran = run(&argv);
    assert_eq!(fs::read(&input_path).unwrap(), input, "{label}: mrualign {args:?} changed its input");
    if let Err(e) = &ran.result {
        assert_eq!(
            fs::read(&out_path).ok().as_deref(),
            Some(SENTINEL),
            "{label}: mrualign {args:?} failed ({e}) and did not leave its output path as it was"
        );
        assert!(
            e.contains(name) || extra.iter().any(|x| e.contains(x.file_name().unwrap().to_str().unwrap())),
            "{label}: mrualign {args:?}: the error does not name the file: {e}"
        );
        assert!(e.chars().count() < 2000, "{label}: an error of {} characters", e.chars().count());
    }
    let left: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{label}: mrualign {args:?} left {left:?}");
    ran
}

/// Runs every mutant of `original` through `commands`; returns (mutants, failed runs).
fn fuzz(
    dir: &Path,
    name: &str,
    original: &[u8],
    commands: &[Command],
    extra: &[&Path],
    mutate: &dyn Fn(&mut Rng) -> (Vec<u8>, String),
    rng: &mut Rng,
) -> (usize, usize) {
    let mut bound = Vec::new();
    for c in commands {
        // An original may be too short for an estimate to tell (an error, not a panic); its
        // run's peak bounds its mutants' all the same: a mutant holds no more pings.
        let ran = check_run(dir, name, original, c, extra, &format!("{name} as it is"));
        if verbose() {
            eprintln!("fuzz: {name} as it is through {}: {:?}, peak {} bytes", c.name, ran.result, ran.peak_bytes);
        }
        bound.push(2 * ran.peak_bytes + (8 << 20));
    }
    let mut failed = 0;
    let n = mutants_per_original();
    for m in 0..n {
        let (bytes, how) = mutate(rng);
        for (c, &limit) in commands.iter().zip(&bound) {
            let label = format!("{name} mutant {m} ({how})");
            let ran = check_run(dir, name, &bytes, c, extra, &label);
            assert!(
                ran.peak_bytes <= limit,
                "{label}: mrualign {} held {} bytes at its peak, above {} (twice the original's, and 8 MiB)",
                c.name,
                ran.peak_bytes,
                limit
            );
            failed += ran.result.is_err() as usize;
        }
    }
    (n, failed)
}

fn shared_data() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    d.is_dir().then_some(d)
}

/// The first records of a GSF file up to about `bytes` bytes: enough for every record kind it
/// holds near its start, short enough for hundreds of runs.
fn gsf_prefix(original: &[u8], bytes: usize) -> Vec<u8> {
    let records = gsf_records(original);
    let end = records.iter().map(|&(at, len)| at + len).take_while(|&e| e <= bytes).last();
    let end = end.unwrap_or_else(|| records.first().map(|&(a, l)| a + l).unwrap_or(original.len()));
    original[..end].to_vec()
}

#[test]
fn gsf_mutants_neither_panic_nor_lose_a_file() {
    let Some(data) = shared_data() else {
        eprintln!("notice: ../shared/data is not here; the GSF mutants are not run");
        return;
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("gsf");
    let commands = [
        Command { name: "dump", args: &["dump", "{in}", "--json", "{out}"] },
        Command { name: "estimate", args: &["estimate", "{in}", "--backend", "moments", "--json", "{out}"] },
        Command { name: "correct", args: &["correct", "{in}", "--alpha-deg", "1.0", "--out", "{out}"] },
    ];
    let mut rng = Rng(seed());
    let mut total = 0;
    let mut files: Vec<_> = fs::read_dir(&data)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "gsf"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no GSF file in {}", data.display());
    for f in files {
        let original = gsf_prefix(&fs::read(&f).unwrap(), 96 << 10);
        let name = f.file_name().unwrap().to_str().unwrap().to_owned();
        let (n, failed) = fuzz(&dir, &name, &original, &commands, &[], &|rng| mutate_gsf(&original, rng), &mut rng);
        eprintln!(
            "fuzz: {name} ({} bytes, {} records): {n} mutants through dump, estimate, correct: {failed} runs refused with an error, none panicked",
            original.len(),
            gsf_records(&original).len(),
        );
        total += n;
    }
    assert!(total > 0);
    let _ = fs::remove_dir_all(&dir);
}

/// A short simulated line in the text format.
fn simulated_line(dir: &Path, seed: u64) -> PathBuf {
    let p = dir.join(format!("line{seed}.csv"));
    let s = p.to_str().unwrap();
    let seed = seed.to_string();
    run(&["simulate", "--out", s, "--pings", "200", "--beams", "24", "--seed", &seed]).result.unwrap();
    p
}

#[test]
fn text_line_mutants_neither_panic_nor_lose_a_file() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("text");
    let line = simulated_line(&dir, 7);
    let original = fs::read_to_string(&line).unwrap();
    let commands = [
        Command { name: "estimate", args: &["estimate", "{in}", "--backend", "moments", "--json", "{out}"] },
        Command { name: "correct", args: &["correct", "{in}", "--alpha-deg", "1.0", "--out", "{out}"] },
    ];
    let mut rng = Rng(seed() ^ 1);
    let (n, failed) =
        fuzz(&dir, "mutant.csv", original.as_bytes(), &commands, &[], &|rng| mutate_text(&original, rng), &mut rng);
    eprintln!("fuzz: a simulated line: {n} mutants through estimate and correct: {failed} runs refused, none panicked");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn partial_mutants_neither_panic_nor_lose_a_file() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("partial");
    let mut partials = Vec::new();
    for seed in [3, 4] {
        let line = simulated_line(&dir, seed);
        let p = dir.join(format!("line{seed}.stats"));
        run(&["estimate", line.to_str().unwrap(), "--backend", "moments", "--partial", p.to_str().unwrap()])
            .result
            .unwrap();
        partials.push(p);
    }
    let original = fs::read_to_string(&partials[0]).unwrap();
    let commands = [Command { name: "merge", args: &["merge", "{in}", "--json", "{out}"] }];
    let mut rng = Rng(seed() ^ 2);
    let other = [partials[1].as_path()];
    let (n, failed) = fuzz(
        &dir,
        "mutant.stats",
        original.as_bytes(),
        &commands,
        &other,
        &|rng| mutate_partial(&original, rng),
        &mut rng,
    );
    eprintln!("fuzz: a partial file: {n} mutants merged with another line's: {failed} refused, none panicked");
    let _ = fs::remove_dir_all(&dir);
}

/// (offset, length) of every datagram of a Kongsberg file, as far as its framing holds: a
/// `.kmall` length counts itself, a `.all` length the bytes after it.
fn kongsberg_datagrams(bytes: &[u8], kmall: bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 4 <= bytes.len() {
        let n = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        let len = if kmall { n } else { n + 4 };
        if len < 8 || at + len > bytes.len() {
            break;
        }
        out.push((at, len));
        at += len;
    }
    out
}

fn mutate_kongsberg(original: &[u8], kmall: bool, rng: &mut Rng) -> (Vec<u8>, String) {
    let mut b = original.to_vec();
    let dgms = kongsberg_datagrams(original, kmall);
    let dgm = |rng: &mut Rng| dgms[rng.below(dgms.len())];
    match rng.below(8) {
        k @ 0..=2 => damage(b, k, rng),
        3 => {
            let (at, len) = dgm(rng);
            let v: u32 = [0, 1, 7, 23, len as u32 - 1, len as u32 + 1, u32::MAX, 1 << 30][rng.below(8)];
            b[at..at + 4].copy_from_slice(&v.to_le_bytes());
            (b, format!("datagram at {at}: length {v}"))
        }
        4 => {
            // A 2-byte count or size field somewhere in a datagram: its extremes.
            let (at, len) = dgm(rng);
            let off = at + 4 + rng.below(len.saturating_sub(6).max(1));
            let v: u16 = [0, 1, 0x7FFF, 0xFFFF][rng.below(4)];
            b[off..off + 2].copy_from_slice(&v.to_le_bytes());
            (b, format!("u16 {v:#06x} at {off}"))
        }
        k => rearrange(original, &dgms, k - 5, "datagram", rng),
    }
}

#[test]
fn kongsberg_mutants_neither_panic_nor_lose_a_file() {
    let Some(data) = shared_data().map(|d| d.join("kongsberg")).filter(|d| d.is_dir()) else {
        eprintln!("notice: ../shared/data/kongsberg is not here; the Kongsberg mutants are not run");
        return;
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("kongsberg");
    let commands = [
        Command { name: "dump", args: &["dump", "{in}", "--json", "{out}"] },
        Command { name: "estimate", args: &["estimate", "{in}", "--backend", "moments", "--json", "{out}"] },
        Command { name: "correct-gsf", args: &["correct", "{in}", "--alpha-deg", "1.0", "--out", "{out}"] },
    ];
    let mut rng = Rng(seed() ^ 3);
    let mut total = 0;
    for name in ["OS01.kmall", "eg.kmall", "EM122_0243.all", "EM2040_Belgica_0077.all"] {
        let Ok(bytes) = fs::read(data.join(name)) else { continue };
        let kmall = name.ends_with(".kmall");
        // The first datagrams up to about 160 kB: pings, attitude and installation.
        let end = kongsberg_datagrams(&bytes, kmall).iter().map(|&(a, l)| a + l).take_while(|&e| e <= 160 << 10).last();
        let original = bytes[..end.unwrap_or(bytes.len())].to_vec();
        let datagrams = kongsberg_datagrams(&original, kmall).len();
        let (n, failed) =
            fuzz(&dir, name, &original, &commands, &[], &|rng| mutate_kongsberg(&original, kmall, rng), &mut rng);
        eprintln!(
            "fuzz: {name} ({} bytes, {datagrams} datagrams): {n} mutants through dump, estimate, correct: {failed} runs refused with an error, none panicked",
            original.len()
        );
        total += n;
    }
    assert!(total > 0);
    let _ = fs::remove_dir_all(&dir);
}
