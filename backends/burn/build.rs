//! Records the version of `burn` this crate is built against, for `hgb_burn::version()`: read
//! from the nearest `Cargo.lock` above the crate (the workspace's, or the crate's own when it
//! is built alone); `0.22` when there is none.

use std::path::Path;

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    let mut version = None;
    for dir in Path::new(&manifest).ancestors() {
        let lock = dir.join("Cargo.lock");
        if let Ok(text) = std::fs::read_to_string(&lock) {
            println!("cargo:rerun-if-changed={}", lock.display());
            version = burn_version(&text);
            break;
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
    println!(
        "cargo:rustc-env=HGB_BURN_VERSION={}",
        version.as_deref().unwrap_or("0.22")
    );
}

/// The version of the `burn` package in a `Cargo.lock`.
fn burn_version(lock: &str) -> Option<String> {
    let mut lines = lock.lines();
    while let Some(line) = lines.next() {
        if line.trim() == "name = \"burn\"" {
            let next = lines.next()?.trim();
            let v = next.strip_prefix("version = \"")?.strip_suffix('"')?;
            return Some(v.to_string());
        }
    }
    None
}
