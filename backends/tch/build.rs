//! Gives this crate's own tests, benches and examples an rpath to libtorch, and passes the
//! libtorch lib directory on to the packages that depend on hgb-tch.
//!
//! torch-sys (`links = "tch"`) reports where libtorch's libraries are as
//! `DEP_TCH_LIBTORCH_LIB`, but gives no binary an rpath, so a test would need
//! `LD_LIBRARY_PATH` to start. This script adds `-Wl,-rpath,<dir>` to the binaries of this
//! package, and, since `DEP_*` variables reach only direct dependents, prints
//! `cargo:libtorch_lib=<dir>` again under this package's own `links = "hgb_tch"` key: a package
//! depending on hgb-tch reads it as `DEP_HGB_TCH_LIBTORCH_LIB` in its build script and adds the
//! same rpath to its own binaries:
//!
//! ```text
//! if let Ok(lib) = std::env::var("DEP_HGB_TCH_LIBTORCH_LIB") {
//!     println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
//! }
//! ```

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    // torch-sys prints the directory on Linux and macOS; elsewhere there is nothing to add.
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        // Applies to this package's linked targets only: its tests (unit and integration),
        // benches and examples.
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        println!("cargo:libtorch_lib={lib}");
    }
}
