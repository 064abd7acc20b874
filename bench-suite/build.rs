//! With the tch backend compiled into hgb, gives hgb-bench an rpath to libtorch (hgb's build
//! script says where it is), so that it runs with no LD_LIBRARY_PATH.

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_HGB_LIBTORCH_LIBDIR");
    if let Ok(dir) = std::env::var("DEP_HGB_LIBTORCH_LIBDIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
