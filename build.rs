//! Build script: a no-op unless the `ur-rtde` feature is on. Then it compiles the C++ side of
//! the ur_rtde bridge (`src/drivers/ur_rtde/bridge.cc` and the cxxbridge output committed as
//! `bridge.gen.cc`, checked against the bridge module so that it cannot go stale) with `cc`,
//! and links against the ur_rtde library installed by `scripts/build-ur-rtde.sh`
//! (`UR_RTDE_PREFIX`, relative to the crate root or absolute; default `target/ur-rtde`), with
//! an rpath so that the binaries find `librtde.so` without `LD_LIBRARY_PATH`.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "ur-rtde")]
    if let Err(e) = ur_rtde::build() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

#[cfg(feature = "ur-rtde")]
mod ur_rtde {
    use std::path::{Path, PathBuf};

    const BRIDGE_RS: &str = "src/drivers/ur_rtde/mod.rs";
    const BRIDGE_GEN: &str = "src/drivers/ur_rtde/bridge.gen.cc";
    const BRIDGE_H: &str = "src/drivers/ur_rtde/bridge.h";
    const BRIDGE_CC: &str = "src/drivers/ur_rtde/bridge.cc";

    /// FNV-1a 64 of the `#[cxx::bridge]` module's lines (to the first line that is exactly
    /// `}`), each with '\n': the same as `scripts/drivers_cxxbridge.sh` records.
    fn bridge_hash(src: &str) -> Option<u64> {
        let lines: Vec<&str> = src.split('\n').collect();
        let start = lines.iter().position(|l| l.starts_with("#[cxx::bridge"))?;
        let end = start + lines[start..].iter().position(|l| *l == "}")?;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for l in &lines[start..=end] {
            for b in l.bytes().chain(std::iter::once(b'\n')) {
                h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
        Some(h)
    }

    fn read(p: &Path) -> Result<String, String> {
        std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))
    }

    fn copy(from: &Path, to: &Path) -> Result<(), String> {
        if let Some(d) = to.parent() {
            std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
        }
        std::fs::copy(from, to)
            .map(|_| ())
            .map_err(|e| format!("copy {} -> {}: {e}", from.display(), to.display()))
    }

    pub fn build() -> Result<(), String> {
        for f in [BRIDGE_RS, BRIDGE_GEN, BRIDGE_H, BRIDGE_CC] {
            println!("cargo:rerun-if-changed={f}");
        }
        println!("cargo:rerun-if-env-changed=UR_RTDE_PREFIX");
        let manifest =
            PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?);
        let out = PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);

        let prefix = std::env::var("UR_RTDE_PREFIX")
            .map(|p| manifest.join(p))
            .unwrap_or_else(|_| manifest.join("target/ur-rtde"));
        let header = prefix.join("include/ur_rtde/rtde_control_interface.h");
        let lib = prefix.join("lib");
        if !header.exists() || !lib.join("librtde.so").exists() {
            return Err(format!(
                "feature ur-rtde: no ur_rtde under {} (want include/ur_rtde/rtde_control_interface.h and lib/librtde.so): run scripts/build-ur-rtde.sh [PREFIX] and set UR_RTDE_PREFIX",
                prefix.display()
            ));
        }
        let lib = lib
            .canonicalize()
            .map_err(|e| format!("{}: {e}", lib.display()))?;

        let want = bridge_hash(&read(&manifest.join(BRIDGE_RS))?)
            .ok_or_else(|| format!("{BRIDGE_RS}: no #[cxx::bridge] module"))?;
        let generated = read(&manifest.join(BRIDGE_GEN))?;
        let have = generated
            .lines()
            .find_map(|l| l.strip_prefix("// bridge-hash: "))
            .and_then(|h| u64::from_str_radix(h.trim(), 16).ok());
        if have != Some(want) {
            return Err(format!(
                "{BRIDGE_GEN} is stale for the bridge in {BRIDGE_RS} (hash {want:016x}, file has {}): run scripts/drivers_cxxbridge.sh",
                have.map_or("none".to_string(), |h| format!("{h:016x}"))
            ));
        }

        // The include layout the generated code expects: "rust/cxx.h" (from the cxx crate)
        // and "shelfbot/src/drivers/ur_rtde/bridge.h".
        let inc = out.join("include");
        let cxx_h = std::env::var("DEP_CXXBRIDGE1_HEADER").map_err(|_| {
            "the cxx crate did not export its header (DEP_CXXBRIDGE1_HEADER)".to_string()
        })?;
        copy(Path::new(&cxx_h), &inc.join("rust/cxx.h"))?;
        copy(
            &manifest.join(BRIDGE_H),
            &inc.join("shelfbot").join(BRIDGE_H),
        )?;

        cc::Build::new()
            .cpp(true)
            .std("c++17")
            .include(&inc)
            // ur_rtde's headers as system headers: their unused-parameter warnings are not ours.
            .flag("-isystem")
            .flag(prefix.join("include").to_string_lossy().as_ref())
            .file(manifest.join(BRIDGE_GEN))
            .file(manifest.join(BRIDGE_CC))
            .try_compile("shelfbot_ur_rtde")
            .map_err(|e| format!("compiling the ur_rtde bridge: {e}"))?;
        println!("cargo:rustc-link-search=native={}", lib.display());
        println!("cargo:rustc-link-lib=dylib=rtde");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
        Ok(())
    }
}
