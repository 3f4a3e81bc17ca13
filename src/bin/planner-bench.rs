//! The planner benchmark binary (run it with `--release`; `scripts/planner_bench.py` runs it
//! beside Fast Downward and prints the comparison table).
//!
//! ```text
//! planner-bench [--config NAME] [--timeout SECONDS] DOMAIN PROBLEM [DOMAIN PROBLEM ...]
//! planner-bench --parse DIR            # parser throughput over every .pddl file under DIR
//! planner-bench --plan-file FILE D P   # also write the plan found (IPC format) to FILE
//! planner-bench --mutex D P             # the mutex groups found (`planner::mutex`), no search
//! planner-bench --no-fallback ...       # any configuration without the portfolio fallback
//! ```
//! Configurations: `default` (lama-first-like: lazy greedy alternating hFF and the landmark
//! count, preferred operators, switching to lama-first's pair (`anytime::FALLBACK`) when it stalls),
//! `default-nofallback` (the same without the switch), `default-lifo` (the default with
//! last-in-first-out ties),
//! `lazy-ff` (the same on hFF alone), `astar-blind`, `astar-hmax`, `astar-lmcut`, `gbfs-ff`,
//! or any `SEARCH:HEURISTIC` such as `lazy-gbfs:lmcount`. One JSON object per problem on
//! stdout.
//!
//! May depend on: the planner's public API (`shelfbot::planner`) only.

use shelfbot::planner::{
    ground, parse_domain, parse_problem, PlanOutcome, Planner, PlannerConfig, SearchKind, Validator,
};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn config(name: &str) -> Option<PlannerConfig> {
    let (search, h) = match name {
        "default" => return Some(PlannerConfig::default()),
        "default-lifo" => {
            return Some(PlannerConfig {
                lifo_ties: true,
                ..PlannerConfig::default()
            })
        }
        // the default without the portfolio fallback (as before issue 20)
        "default-nofallback" => {
            return Some(PlannerConfig {
                stall_expansions: None,
                ..PlannerConfig::default()
            })
        }
        "astar-blind" => (SearchKind::Astar, "blind"),
        "astar-hmax" => (SearchKind::Astar, "hmax"),
        "astar-lmcut" => (SearchKind::Astar, "lmcut"),
        "gbfs-ff" => (SearchKind::Gbfs, "ff"),
        "lazy-ff" => (SearchKind::LazyGbfs, "ff"),
        other => {
            // SEARCH:HEURISTIC, e.g. `lazy-gbfs:lmcount`
            let (s, h) = other.split_once(':')?;
            return Some(PlannerConfig {
                search: s.parse().ok()?,
                heuristic: h.into(),
                ..PlannerConfig::default()
            });
        }
    };
    Some(PlannerConfig {
        search,
        heuristic: h.into(),
        ..PlannerConfig::default()
    })
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "pddl") {
                out.push(p);
            }
        }
    }
}

fn parse_bench(dir: &Path) {
    let mut files = Vec::new();
    walk(dir, &mut files);
    files.sort();
    let texts: Vec<(String, String)> = files
        .iter()
        .filter_map(|f| {
            std::fs::read_to_string(f)
                .ok()
                .map(|t| (f.display().to_string(), t))
        })
        .collect();
    let bytes: usize = texts.iter().map(|t| t.1.len()).sum();
    let c0 = cpu_seconds();
    let t = Instant::now();
    let mut ok = 0;
    for (name, text) in &texts {
        let is_domain = name.contains("domain");
        let r = if is_domain {
            parse_domain(text, name).is_ok()
        } else {
            parse_problem(text, name).is_ok()
        };
        ok += usize::from(r);
    }
    let s = t.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - c0;
    println!(
        "{{\"parse_files\": {}, \"parsed_ok\": {ok}, \"bytes\": {bytes}, \"seconds\": {s:.3}, \"mb_per_s\": {:.1}, \"cpu_seconds\": {cpu:.3}, \"mb_per_cpu_s\": {:.1}}}",
        texts.len(),
        bytes as f64 / 1e6 / s,
        bytes as f64 / 1e6 / cpu.max(1e-9)
    );
}

/// User plus system CPU time of this process in seconds (from `/proc/self/stat`, 10 ms
/// ticks); 0 where unavailable. Less sensitive than wall time to other load on the machine.
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = s.rsplit_once(')')?.1;
            let f: Vec<&str> = rest.split_whitespace().collect();
            let ut: f64 = f.get(11)?.parse().ok()?;
            let st: f64 = f.get(12)?.parse().ok()?;
            Some((ut + st) / 100.0)
        })
        .unwrap_or(0.0)
}

/// One JSON line: the facts of the ground task, its mutex groups (count, facts in them) and
/// the invariants they come from.
fn mutex_report(
    d: &shelfbot::planner::ast::Domain,
    p: &shelfbot::planner::ast::Problem,
    pfile: &str,
    cfg: &PlannerConfig,
) {
    let Ok(task) = ground(d, p, cfg.ground_limits) else {
        println!("{{\"problem\": {pfile:?}, \"outcome\": \"error\"}}");
        return;
    };
    let t0 = Instant::now();
    let mx = shelfbot::planner::mutex::MutexGroups::new(&task);
    let size: usize = mx.groups.iter().map(|g| g.len()).sum();
    println!(
        "{{\"problem\": {pfile:?}, \"facts\": {}, \"mutex_groups\": {}, \"mutex_size\": {size}, \"mutex_ms\": {:.1}, \"invariants\": {:?}}}",
        task.facts.len(),
        mx.groups.len(),
        t0.elapsed().as_secs_f64() * 1e3,
        mx.invariants
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut cfg_name = "default".to_string();
    let mut timeout = 60.0;
    let mut files = Vec::new();
    let mut plan_file: Option<String> = None;
    let mut mutex = false;
    let mut no_fallback = false;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--config" => {
                cfg_name = args.get(i + 1).cloned().unwrap_or_default();
                i += 2;
            }
            "--timeout" => {
                timeout = args.get(i + 1).and_then(|t| t.parse().ok()).unwrap_or(60.0);
                i += 2;
            }
            "--no-fallback" => {
                no_fallback = true;
                i += 1;
            }
            "--mutex" => {
                mutex = true;
                i += 1;
            }
            "--plan-file" => {
                plan_file = args.get(i + 1).cloned();
                i += 2;
            }
            "--parse" => {
                parse_bench(Path::new(
                    args.get(i + 1).map(|s| s.as_str()).unwrap_or("."),
                ));
                return;
            }
            _ => {
                files.push(args[i].clone());
                i += 1;
            }
        }
    }
    let Some(mut cfg) = config(&cfg_name) else {
        eprintln!("unknown config {cfg_name}");
        std::process::exit(1);
    };
    cfg.timeout = Some(Duration::from_secs_f64(timeout));
    if no_fallback {
        cfg.stall_expansions = None;
    }
    for pair in files.chunks(2) {
        let [dfile, pfile] = pair else {
            eprintln!("problems come in DOMAIN PROBLEM pairs");
            std::process::exit(1);
        };
        let t0 = Instant::now();
        let d = std::fs::read_to_string(dfile)
            .map_err(|e| e.to_string())
            .and_then(|s| parse_domain(&s, dfile).map_err(|e| e.to_string()));
        let p = std::fs::read_to_string(pfile)
            .map_err(|e| e.to_string())
            .and_then(|s| parse_problem(&s, pfile).map_err(|e| e.to_string()));
        let (d, p) = match (d, p) {
            (Ok(d), Ok(p)) => (d, p),
            (Err(e), _) | (_, Err(e)) => {
                println!("{{\"problem\": {:?}, \"config\": {cfg_name:?}, \"outcome\": \"error\", \"error\": {e:?}}}", pfile);
                continue;
            }
        };
        if mutex {
            mutex_report(&d, &p, pfile, &cfg);
            continue;
        }
        let planner = Planner::new(cfg.clone());
        let r = planner.plan(&d, &p);
        let wall = t0.elapsed().as_secs_f64();
        match r {
            Err(e) => println!("{{\"problem\": {pfile:?}, \"config\": {cfg_name:?}, \"outcome\": \"error\", \"error\": {:?}}}", e.to_string()),
            Ok(r) => {
                let (outcome, cost, valid) = match &r.outcome {
                    PlanOutcome::Found(plan) => {
                        let valid = Validator::validate(&d, &p, &plan.steps).map(|v| v.valid).unwrap_or(false);
                        if let Some(f) = &plan_file
                            && let Err(e) = std::fs::write(f, plan.to_ipc())
                        {
                            eprintln!("cannot write {f}: {e}");
                        }
                        ("solved", plan.cost, valid)
                    }
                    PlanOutcome::Unsolvable => ("unsolvable", 0.0, true),
                    PlanOutcome::LimitReached => ("limit", 0.0, true),
                };
                let s = &r.stats;
                let (nfacts, nops, naxioms) = ground(&d, &p, cfg.ground_limits)
                    .map(|t| (t.facts.len(), t.ops.len(), t.axioms.len()))
                    .unwrap_or_default();
                let exp_s = if s.search_ms > 0.0 { s.expanded as f64 / (s.search_ms / 1e3) } else { 0.0 };
                let found_by = s.improvements.last().map_or("", |i| i.config.as_str());
                println!(
                    "{{\"problem\": {pfile:?}, \"config\": {cfg_name:?}, \"outcome\": \"{outcome}\", \"valid\": {valid}, \"wall_s\": {wall:.3}, \"translate_ms\": {:.1}, \"search_ms\": {:.1}, \"expanded\": {}, \"generated\": {}, \"evaluated\": {}, \"cost\": {cost}, \"plan_length\": {}, \"expansions_per_s\": {exp_s:.0}, \"peak_memory_kb\": {}, \"facts\": {nfacts}, \"ops\": {nops}, \"axioms\": {naxioms}, \"found_by\": {found_by:?}, \"longest_stall\": {}}}",
                    s.translate_ms, s.search_ms, s.expanded, s.generated, s.evaluated, s.plan_length, s.peak_memory_kb, s.longest_stall
                );
            }
        }
    }
}
