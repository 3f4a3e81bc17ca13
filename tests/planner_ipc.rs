//! Walks every file of the IPC benchmark set (`../shared/data/pddl`, or `$SHELFBOT_PDDL_DATA`):
//! every domain and problem parses, passes `check` (each problem against its domain) and
//! print-then-reparse gives an equal AST. Prints a count per domain.

use shelfbot::planner::{check_files, parse_domain, parse_problem, print_domain, print_problem};
use std::path::{Path, PathBuf};

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("SHELFBOT_PDDL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pddl"));
    dir.is_dir().then_some(dir)
}

/// (domain file, problem files) pairs of one benchmark directory.
pub fn pairs(dir: &Path) -> Vec<(PathBuf, Vec<PathBuf>)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "pddl"))
        .collect();
    files.sort();
    let is_domain = |p: &Path| p.file_name().unwrap().to_string_lossy().contains("domain");
    let domains: Vec<PathBuf> = files.iter().filter(|p| is_domain(p)).cloned().collect();
    let problems: Vec<PathBuf> = files.iter().filter(|p| !is_domain(p)).cloned().collect();
    let mut out: Vec<(PathBuf, Vec<PathBuf>)> =
        domains.iter().map(|d| (d.clone(), Vec::new())).collect();
    for p in problems {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        // pNN-domain.pddl belongs to pNN-*.pddl; otherwise domain.pddl
        let own = name
            .split('-')
            .next()
            .map(|pre| format!("{pre}-domain.pddl"));
        let idx = out
            .iter()
            .position(|(d, _)| Some(d.file_name().unwrap().to_string_lossy().to_string()) == own)
            .or_else(|| {
                out.iter()
                    .position(|(d, _)| d.file_name().unwrap() == "domain.pddl")
            })
            .expect("a domain file");
        out[idx].1.push(p);
    }
    out
}

#[test]
fn every_ipc_file_parses_checks_and_roundtrips() {
    let Some(dir) = data_dir() else {
        eprintln!("SKIPPED: no IPC data directory (set SHELFBOT_PDDL_DATA)");
        return;
    };
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    assert!(
        dirs.len() >= 20,
        "expected the 20 IPC domains, found {}",
        dirs.len()
    );
    let mut failures = Vec::new();
    let mut total = 0;
    for d in &dirs {
        let mut count = 0;
        for (dfile, problems) in pairs(d) {
            let dsrc = std::fs::read_to_string(&dfile).unwrap();
            let dname = dfile.display().to_string();
            match parse_domain(&dsrc, &dname) {
                Ok(ast) => {
                    count += 1;
                    let again = parse_domain(&print_domain(&ast), "printed");
                    if again.as_ref().ok() != Some(&ast) {
                        failures.push(format!("{dname}: print/reparse differs ({again:?})"));
                    }
                }
                Err(e) => failures.push(e.to_string()),
            }
            for p in problems {
                let psrc = std::fs::read_to_string(&p).unwrap();
                let pname = p.display().to_string();
                match parse_problem(&psrc, &pname) {
                    Ok(ast) => {
                        let again = parse_problem(&print_problem(&ast), "printed");
                        if again.as_ref().ok() != Some(&ast) {
                            failures.push(format!("{pname}: print/reparse differs"));
                        }
                    }
                    Err(e) => {
                        failures.push(e.to_string());
                        continue;
                    }
                }
                let diags = check_files(&dsrc, &dname, Some((&psrc, &pname)));
                match diags.iter().find(|d| !d.is_warning()) {
                    Some(e) => failures.push(e.to_string()),
                    None => count += 1,
                }
            }
        }
        total += count;
        println!(
            "{:28} {count:4} files ok",
            d.file_name().unwrap().to_string_lossy()
        );
    }
    println!("total {total} files ok, {} failures", failures.len());
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
