//! Build script: a no-op unless the `ur-rtde` feature is on; then it compiles the cxx bridge
//! to ur_rtde and links against the library installed by `scripts/build-ur-rtde.sh`
//! (`UR_RTDE_PREFIX`, default `target/ur-rtde`).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "ur-rtde")]
    ur_rtde();
}

#[cfg(feature = "ur-rtde")]
fn ur_rtde() {
    use std::path::PathBuf;
    println!("cargo:rerun-if-env-changed=UR_RTDE_PREFIX");
    println!("cargo:rerun-if-changed=src/drivers/ur_rtde/bridge.h");
    println!("cargo:rerun-if-changed=src/drivers/ur_rtde/bridge.cc");
    let manifest =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into()));
    let prefix = std::env::var("UR_RTDE_PREFIX")
        .map(PathBuf::from)
        .unwrap_or_else(|_| manifest.join("target/ur-rtde"));
    let header = prefix.join("include/ur_rtde/rtde_control_interface.h");
    if !header.exists() {
        println!(
            "cargo:warning=ur_rtde not found under {}: run scripts/build-ur-rtde.sh (or set UR_RTDE_PREFIX)",
            prefix.display()
        );
    }
    cxx_build::bridge("src/drivers/ur_rtde/mod.rs")
        .file("src/drivers/ur_rtde/bridge.cc")
        .include(prefix.join("include"))
        .std("c++17")
        .compile("shelfbot_ur_rtde");
    let lib = prefix.join("lib");
    println!("cargo:rustc-link-search=native={}", lib.display());
    println!("cargo:rustc-link-lib=dylib=rtde");
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
}
