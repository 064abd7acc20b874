//! Gives this crate's own tests, benches and examples an rpath to libtorch, passes the libtorch
//! lib directory on to the packages that depend on hgb-tch, and records libtorch's version.
//!
//! torch-sys (`links = "tch"`) reports where libtorch's libraries are as
//! `DEP_TCH_LIBTORCH_LIB`, but gives no binary an rpath, so a test would need
//! `LD_LIBRARY_PATH` to start. This script adds `-Wl,-rpath,<dir>` to the binaries of this
//! package. A `rustc-link-arg` reaches only the package that prints it, and `DEP_*` variables
//! only direct dependents, so the directory is printed again as `libdir` under this package's
//! own `links = "hgb_tch"` key: a package depending on hgb-tch reads it as
//! `DEP_HGB_TCH_LIBDIR` in its build script and gives its own binaries the same rpath:
//!
//! ```text
//! if let Ok(dir) = std::env::var("DEP_HGB_TCH_LIBDIR") {
//!     println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
//! }
//! ```
//!
//! The version of the libtorch built against (`TchBackend::version`) is read from the
//! distribution: `build-version` (libtorch archives), `version.py` (a PyTorch wheel), or the
//! `TORCH_VERSION_*` macros of its headers; libtorch has no run-time call that reports it.

use std::path::Path;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    // torch-sys prints the directory on Linux and macOS; elsewhere there is nothing to add.
    let lib = std::env::var("DEP_TCH_LIBTORCH_LIB").ok();
    if let Some(lib) = &lib {
        // Applies to this package's linked targets only: its tests (unit and integration),
        // benches and examples.
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        println!("cargo:libdir={lib}");
    }
    let version = lib
        .as_deref()
        .and_then(|lib| Path::new(lib).parent())
        .and_then(libtorch_version)
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=HGB_TCH_LIBTORCH_VERSION={version}");
}

/// The version of the libtorch at `root` (the directory holding `lib` and `include`).
fn libtorch_version(root: &Path) -> Option<String> {
    // Only a file that exists is watched: cargo reruns a build script on every build while a
    // path it watches is missing, and every crate above hgb-tch would compile again each time.
    let read = |p: &str| {
        let path = root.join(p);
        let text = std::fs::read_to_string(&path).ok()?;
        println!("cargo:rerun-if-changed={}", path.display());
        Some(text)
    };
    if let Some(v) = read("build-version") {
        return Some(v.trim().to_owned());
    }
    if let Some(py) = read("version.py") {
        // `__version__ = '2.13.0+cu130'`
        let v = py.lines().find_map(|l| {
            let rest = l
                .strip_prefix("__version__")?
                .trim_start()
                .strip_prefix('=')?;
            Some(rest.trim().trim_matches(['\'', '"']).to_owned())
        });
        if v.is_some() {
            return v;
        }
    }
    let h = read("include/torch/headeronly/version.h")?;
    let part = |name: &str| {
        h.lines().find_map(|l| {
            let rest = l.trim().strip_prefix("#define")?.trim_start();
            let rest = rest.strip_prefix(name)?;
            rest.starts_with(char::is_whitespace)
                .then(|| rest.trim().to_owned())
        })
    };
    Some(format!(
        "{}.{}.{}",
        part("TORCH_VERSION_MAJOR")?,
        part("TORCH_VERSION_MINOR")?,
        part("TORCH_VERSION_PATCH")?
    ))
}
