//! Tidy checks: the architecture rules the compiler cannot express, as plain tests
//! (rust-analyzer's `tidy.rs`). Each failure names the file or the dependency path
//! and the fix.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file below `dir`, sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// `cargo tree` for one package, normal dependencies only, features resolved for
/// that package alone (as a robot building only it would get them).
fn cargo_tree(package: &str, extra: &[&str]) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "tree",
            "--locked",
            "--offline",
            "-e",
            "normal",
            "-p",
            package,
        ])
        .args(extra)
        .current_dir(root())
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree -p {package} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("cargo tree prints UTF-8")
}

/// Package names in a `--prefix none --format {p}` listing.
fn names(listing: &str) -> BTreeSet<String> {
    listing
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

#[test]
fn pure_crates_stay_pure() {
    let banned = [
        "tokio", "serde", "prost", "sqlx", "tonic", "axum", "hyper", "mio",
    ];
    let mut found = Vec::new();
    for pure in ["spatiogram", "vision", "synth"] {
        let all = names(&cargo_tree(pure, &["--prefix", "none", "--format", "{p}"]));
        for dep in banned.iter().filter(|b| all.contains(**b)) {
            found.push(format!(
                "{pure} reaches {dep}:\n{}",
                cargo_tree(pure, &["-i", dep])
            ));
        }
    }
    assert!(
        found.is_empty(),
        "the pure core reaches I/O, async or wire crates (remove the dependency, or move \
         the code into the service):\n{}",
        found.join("\n")
    );
    let workspace = ["spatiogram", "vision", "synth", "landmark-registry"];
    let inner = |package: &str| -> Vec<String> {
        let direct = cargo_tree(
            package,
            &["--depth", "1", "--prefix", "none", "--format", "{p}"],
        );
        names(&direct)
            .into_iter()
            .filter(|d| d != package && workspace.contains(&d.as_str()))
            .collect()
    };
    assert!(
        inner("spatiogram").is_empty(),
        "spatiogram depends on no workspace crate"
    );
    assert_eq!(
        inner("vision"),
        ["spatiogram"],
        "vision depends on spatiogram only"
    );
    assert_eq!(
        inner("synth"),
        ["spatiogram", "vision"],
        "synth depends on the core only"
    );
}

/// Lines of `file` whose code names `crate::<module>` for one of `modules`.
fn mentions(file: &Path, modules: &[&str]) -> Vec<String> {
    let names = |code: &str, m: &str| {
        let needle = format!("crate::{m}");
        code.match_indices(&needle).any(|(at, _)| {
            let next = code[at + needle.len()..].chars().next();
            !next.is_some_and(|c| c.is_alphanumeric() || c == '_')
        })
    };
    let text = std::fs::read_to_string(file).unwrap();
    text.lines()
        .enumerate()
        .filter(|(_, line)| {
            let code = line.split("//").next().unwrap_or("");
            modules.iter().any(|m| names(code, m))
        })
        .map(|(i, line)| format!("{}:{}: {}", file.display(), i + 1, line.trim()))
        .collect()
}

#[test]
fn lower_layers_never_import_upper_ones() {
    let src = root().join("src");
    let rules: [(&str, &[&str]); 4] = [
        ("store", &["registry", "api", "cli", "config", "auth"]),
        (
            "wire",
            &["registry", "api", "cli", "config", "store", "auth"],
        ),
        ("registry", &["api", "cli", "config", "auth"]),
        (
            "domain.rs",
            &["registry", "api", "cli", "config", "store", "wire", "auth"],
        ),
    ];
    let mut found = Vec::new();
    for (module, forbidden) in rules {
        let path = src.join(module);
        let files = if path.is_dir() {
            rust_files(&path)
        } else {
            vec![path]
        };
        for file in files {
            found.extend(mentions(&file, forbidden));
        }
    }
    assert!(
        found.is_empty(),
        "an import runs back up the layers (ARCHITECTURE.md, \"Invariants\"); move the type \
         down or convert at the upper layer:\n  {}",
        found.join("\n  ")
    );
}

#[test]
fn every_core_and_registry_file_says_what_it_is_for() {
    let mut dirs: Vec<PathBuf> = ["spatiogram", "vision", "synth"]
        .iter()
        .map(|c| root().join("crates").join(c).join("src"))
        .collect();
    dirs.push(root().join("src/registry"));
    let missing: Vec<String> = dirs
        .iter()
        .flat_map(|d| rust_files(d))
        .filter(|f| {
            let text = std::fs::read_to_string(f).unwrap();
            !text.trim_start().starts_with("//!")
        })
        .map(|f| f.display().to_string())
        .collect();
    assert!(
        missing.is_empty(),
        "these files do not open with a `//!` doc saying what they are for:\n  {}",
        missing.join("\n  ")
    );
}
