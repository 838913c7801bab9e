//! The README's requirement tables (the safety model, and any other table whose last
//! column is "test") are the map from a requirement to its proof: every test they name must
//! exist, so a renamed or deleted test cannot leave a requirement looking proven.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const REPO: &str = env!("CARGO_MANIFEST_DIR");
/// Where tests live: the app, the crates, their integration tests.
const SOURCES: [&str; 5] = ["src", "tests", "rt", "wire", "interface"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n != "target") {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Every `fn name` in the tree (test functions, proptest properties and helpers alike).
fn function_names() -> BTreeSet<String> {
    let mut files = Vec::new();
    for d in SOURCES {
        rust_files(&Path::new(REPO).join(d), &mut files);
    }
    let mut names = BTreeSet::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, _) in text.match_indices("fn ") {
            let before = text[..i].chars().next_back();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue;
            }
            let name: String = text[i + 3..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                names.insert(name);
            }
        }
    }
    names
}

fn cells(row: &str) -> Vec<&str> {
    let row = row.trim().trim_start_matches('|').trim_end_matches('|');
    row.split('|').map(str::trim).collect()
}

/// (backticked text, whether it is in a run of fuzz target names) for one table cell.
fn cited(cell: &str) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    let mut rest = cell;
    let mut fuzz = false;
    while let Some(open) = rest.find('`') {
        let Some(len) = rest[open + 1..].find('`') else {
            break;
        };
        let gap = rest[..open].trim();
        fuzz = if gap.ends_with("fuzz target") || gap.ends_with("fuzz targets") {
            true
        } else {
            fuzz && (gap == "," || gap.is_empty())
        };
        out.push((rest[open + 1..open + 1 + len].to_string(), fuzz));
        rest = &rest[open + 2 + len..];
    }
    out
}

#[test]
fn readme_tables_name_only_tests_that_exist() {
    let readme = std::fs::read_to_string(Path::new(REPO).join("README.md")).unwrap();
    let fns = function_names();
    let bounded = std::fs::read_to_string(Path::new(REPO).join("fuzz/run-bounded.sh")).unwrap();
    let lines: Vec<&str> = readme.lines().collect();
    let (mut checked, mut missing) = (0, Vec::new());
    let mut i = 0;
    while i < lines.len() {
        let header = cells(lines[i]);
        let is_test_table = lines[i].trim_start().starts_with('|')
            && header
                .last()
                .is_some_and(|c| c.eq_ignore_ascii_case("test") || c.eq_ignore_ascii_case("tests"));
        if !is_test_table {
            i += 1;
            continue;
        }
        i += 2; // the header and its |---| line
        while i < lines.len() && lines[i].trim_start().starts_with('|') {
            let row = cells(lines[i]);
            let at = i + 1;
            for (name, fuzz) in cited(row.last().copied().unwrap_or_default()) {
                let ident =
                    !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
                let ok = if fuzz {
                    Path::new(REPO)
                        .join(format!("fuzz/fuzz_targets/{name}.rs"))
                        .is_file()
                        && bounded.contains(&name)
                } else if name.ends_with(".rs") || name.contains('/') {
                    Path::new(REPO).join(&name).exists()
                } else if ident {
                    fns.contains(&name)
                } else {
                    continue; // prose in backticks, e.g. `dgui run`
                };
                checked += 1;
                if !ok {
                    missing.push(format!("README.md:{at}: `{name}`"));
                }
            }
            i += 1;
        }
    }
    assert!(
        checked > 40,
        "found only {checked} test names: is the table still there?"
    );
    assert!(
        missing.is_empty(),
        "the README cites tests that do not exist (fuzz targets must also run in \
         fuzz/run-bounded.sh):\n{}",
        missing.join("\n")
    );
}

#[test]
fn the_citation_reader_tells_fuzz_targets_from_tests() {
    let got = cited("`a_test` (property), fuzz target `csv`; fuzz targets `x`, `y`; `tests/t.rs`");
    let want = [
        ("a_test", false),
        ("csv", true),
        ("x", true),
        ("y", true),
        ("tests/t.rs", false),
    ];
    let got: Vec<(&str, bool)> = got.iter().map(|(n, f)| (n.as_str(), *f)).collect();
    assert_eq!(got, want);
}
