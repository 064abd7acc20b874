//! Records the versions of the ML frameworks this build links (from Cargo.lock), so that
//! `hgb backends` can report them; with the `tch` feature, gives the binaries an rpath to
//! libtorch, so that they run with no LD_LIBRARY_PATH, and tells the packages that depend on
//! hgb where libtorch is (`links = "hgb"`).

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_HGB_TCH_LIBDIR");
    if let Ok(dir) = std::env::var("DEP_HGB_TCH_LIBDIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
        // for the packages that link hgb (DEP_HGB_LIBTORCH_LIBDIR): the bench suite
        println!("cargo:libtorch_libdir={dir}");
    }
    println!("cargo:rerun-if-changed=Cargo.lock");
    let lock = std::fs::read_to_string("Cargo.lock").unwrap_or_default();
    let lock: toml::Table = toml::from_str(&lock).unwrap_or_default();
    let packages = lock
        .get("package")
        .and_then(|p| p.as_array())
        .cloned()
        .unwrap_or_default();
    for krate in ["candle-core", "burn", "tch"] {
        let version = packages
            .iter()
            .find(|p| p.get("name").and_then(|n| n.as_str()) == Some(krate))
            .and_then(|p| p.get("version").and_then(|v| v.as_str()))
            .unwrap_or("unknown");
        let var = krate.replace('-', "_").to_uppercase();
        println!("cargo:rustc-env=HGB_{var}_VERSION={version}");
    }
}
