//! The library's stages point one way: no module uses a module of a later stage. The order is
//! the pipeline's (ARCHITECTURE.md): conventions and numerics, the line model, the readers and
//! writers, the simulator, screening, detrending and correction, the engines, the estimate,
//! the joint model, what is made of an estimate (partials, report), the benchmarks, the survey
//! pipeline, the command line. Test code (`tests.rs`, what follows `#[cfg(test)]`) may use
//! anything.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Each top-level module of the library (`crates/core/src/`) and of the command line (`src/`)
/// and its stage; a module may use its own stage and earlier ones.
const STAGES: &[(&str, u32)] = &[
    ("geometry", 0),
    ("wavelet", 0),
    ("spectrum", 0),
    ("mounting", 1),
    ("survey", 1),
    ("screen", 2),
    ("correct", 2),
    ("io", 3),
    ("sim", 4),
    ("detrend", 5),
    ("engine", 6),
    ("groups", 6),
    ("estimate", 7),
    ("joint", 8),
    ("partial", 9),
    ("report", 9),
    ("bench", 10),
    ("coverage", 10),
    ("pipeline", 11),
    ("cli", 12),
];

fn stage(module: &str) -> Option<u32> {
    STAGES.iter().find(|(m, _)| *m == module).map(|(_, s)| *s)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules named after `crate::` in `code`, grouped imports
/// (`use crate::{a::X, b}`) included.
fn crate_modules(code: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect() };
    let mut rest = code;
    while let Some(k) = rest.find("crate::") {
        rest = &rest[k + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // The top-level names of the brace group, at depth 0.
            let (mut depth, mut start) = (0usize, 0usize);
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        found.insert(ident(group[start..i].trim()));
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        found.insert(ident(group[start..i].trim()));
                        start = i + 1;
                    }
                    _ => {}
                }
            }
        } else {
            found.insert(ident(rest));
        }
    }
    found.retain(|m| !m.is_empty());
    found
}

/// The code of a file that is not test code, comments left out.
fn library_code(text: &str) -> String {
    let body = match text.find("#[cfg(test)]") {
        Some(k) => &text[..k],
        None => text,
    };
    body.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

#[test]
fn no_module_uses_a_later_stage() {
    // The library (crates/core) and the command line over it (this package's src/, whose
    // `crate::` paths reach the library's modules through its re-export).
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for src in [root.join("crates/core/src"), root.join("src")] {
        let mut found = Vec::new();
        rust_files(&src, &mut found);
        files.extend(found.into_iter().map(|f| (src.clone(), f)));
    }
    files.sort();
    assert!(files.len() > 50, "the library's sources were not found: {} files", files.len());
    let mut wrong = Vec::new();
    let mut unknown = BTreeSet::new();
    for (src, f) in &files {
        let rel = f.strip_prefix(src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_str().unwrap().trim_end_matches(".rs").to_string();
        let test_code =
            rel.file_name().is_some_and(|n| n == "tests.rs") || rel.components().any(|c| c.as_os_str() == "tests");
        if top == "lib" || top == "main" || test_code {
            continue;
        }
        let Some(own) = stage(&top) else {
            unknown.insert(top);
            continue;
        };
        let text = std::fs::read_to_string(f).unwrap();
        for m in crate_modules(&library_code(&text)) {
            match stage(&m) {
                Some(s) if s > own => {
                    wrong.push(format!("{} (stage {own}) uses crate::{m} (stage {s})", rel.display()))
                }
                Some(_) => {}
                None => {
                    unknown.insert(m);
                }
            }
        }
    }
    assert!(unknown.is_empty(), "modules without a stage in STAGES: {unknown:?}");
    assert!(wrong.is_empty(), "{} uses of a later stage:\n{}", wrong.len(), wrong.join("\n"));
}

#[test]
fn the_import_reader_sees_grouped_and_nested_imports() {
    let code = "use crate::{engine::{cpu::CpuEngine, Engine}, survey::Line};\nfn f() { crate::io::gsf::read(p); }";
    let found: Vec<String> = crate_modules(code).into_iter().collect();
    assert_eq!(found, ["engine", "io", "survey"]);
    assert_eq!(library_code("use crate::a;\n// crate::b\n#[cfg(test)]\nuse crate::c;"), "use crate::a;");
}

/// The GSF codec (crates/gsf) depends on nothing of mrualign's: its manifest names no
/// mrualign package and its code names no module of the library.
#[test]
fn the_gsf_codec_stands_alone() {
    let gsf = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/gsf");
    let manifest = std::fs::read_to_string(gsf.join("Cargo.toml")).unwrap();
    assert!(!manifest.contains("mrualign"), "crates/gsf/Cargo.toml depends on mrualign");
    let mut files = Vec::new();
    rust_files(&gsf.join("src"), &mut files);
    assert!(!files.is_empty());
    for f in files {
        let code = library_code(&std::fs::read_to_string(&f).unwrap());
        let named: Vec<String> = crate_modules(&code).into_iter().filter(|m| stage(m).is_some()).collect();
        assert!(named.is_empty(), "{} names the library's modules {named:?}", f.display());
        assert!(!code.contains("mrualign"), "{} names mrualign", f.display());
    }
}

/// Every path the map documents name (in backquotes, from the repository's root) is in the
/// repository: README.md, ARCHITECTURE.md and DESIGN.md point at nothing that is not there.
#[test]
fn the_documents_name_only_files_that_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tops = ["src/", "crates/", "tests/", "scripts/", "benches/", ".ci/"];
    let mut missing = Vec::new();
    let mut checked = 0;
    for doc in ["README.md", "ARCHITECTURE.md", "DESIGN.md"] {
        let text = std::fs::read_to_string(root.join(doc)).unwrap();
        for (i, quoted) in text.split('`').enumerate() {
            // Odd pieces are inside backquotes; a path is one word.
            if i % 2 == 0 || quoted.contains(char::is_whitespace) || !tops.iter().any(|t| quoted.starts_with(t)) {
                continue;
            }
            // `tests/suite/gsf_*.rs`: a pattern, and what it names is the folder's.
            let path = quoted.split(['*', ':']).next().unwrap().trim_end_matches(['.', ',']);
            let path = if quoted.contains('*') { path.rsplit_once('/').map_or(path, |(d, _)| d) } else { path };
            checked += 1;
            if !root.join(path).exists() {
                missing.push(format!("{doc}: `{quoted}`"));
            }
        }
    }
    assert!(checked > 20, "only {checked} paths found in the documents");
    assert!(missing.is_empty(), "the documents name files that are not in the repository:\n{}", missing.join("\n"));
}
