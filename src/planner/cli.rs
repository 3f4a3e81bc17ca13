//! `shelfbot check`, `shelfbot plan`, `shelfbot validate`.
//!
//! Exit codes (grouped as in Fast Downward): 0 plan found / input valid, 1 input error or
//! invalid plan, 10 proven unsolvable, 11 time or memory limit reached.
//!
//! May depend on: the planner's public API (`planner`'s own functions and the `api` types it
//! re-exports), `planner::ast`, `planner::heuristic` (the registry), `planner::search`
//! (statistics); `clap` and `anyhow` for the command line.

use super::{
    check_files, parse_domain, parse_problem, PlanOutcome, PlanStep, Planner, PlannerConfig,
    SearchKind, Validator,
};
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Exit code: plan found (or input valid).
pub const EXIT_OK: u8 = 0;
/// Exit code: input error, or an invalid plan for `validate`.
pub const EXIT_INPUT_ERROR: u8 = 1;
/// Exit code: the task is proven unsolvable.
pub const EXIT_UNSOLVABLE: u8 = 10;
/// Exit code: time or memory limit reached.
pub const EXIT_LIMIT: u8 = 11;

/// `shelfbot check DOMAIN [PROBLEM]`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The domain file.
    pub domain: PathBuf,
    /// An optional problem file.
    pub problem: Option<PathBuf>,
    /// Do not print warnings.
    #[arg(long)]
    pub no_warnings: bool,
}

/// `shelfbot plan DOMAIN PROBLEM`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The domain file.
    pub domain: PathBuf,
    /// The problem file.
    pub problem: PathBuf,
    /// Search engine: astar, wastar, gbfs, lazy-gbfs, anytime (default: lazy-gbfs with
    /// preferred operators, a lama-first-like configuration; anytime: LAMA's schedule of a
    /// greedy first plan, then weighted A* with falling weights and A* + LM-cut, each bounded
    /// by the best cost so far, until --timeout; it prints every improvement and ignores
    /// --heuristic and --weight).
    #[arg(long, default_value = "lazy-gbfs")]
    pub search: SearchKind,
    /// Heuristic: blind, goalcount, hmax, hadd, ff, lmcut, lmcount, or several joined by `+`
    /// for lazy-gbfs to alternate between (default: `ff+lmcount` for lazy-gbfs, as
    /// lama-first; `ff` for the other searches).
    #[arg(long)]
    pub heuristic: Option<String>,
    /// Weight for weighted A*.
    #[arg(long, default_value_t = 5.0)]
    pub weight: f64,
    /// Time limit in seconds (grounding and search).
    #[arg(long)]
    pub timeout: Option<f64>,
    /// Memory limit for the search in MiB.
    #[arg(long = "memory-limit")]
    pub memory_limit: Option<u64>,
    /// lazy-gbfs: break ties between equal heuristic values last-in-first-out (deeper first;
    /// sometimes faster, usually longer plans) instead of first-in-first-out.
    #[arg(long)]
    pub lifo: bool,
    /// lazy-gbfs alternating several heuristics (the default) and anytime's first phase:
    /// after this many expansions without a new best heuristic value, switch to lazy-gbfs on
    /// `ff+lmcount-disj-nopref` (lama-first's pair) for the rest of the time limit (0: never
    /// switch).
    #[arg(long = "stall-expansions", default_value_t = super::anytime::STALL_EXPANSIONS)]
    pub stall_expansions: u64,
    /// Also write the plan (IPC format) to this file.
    #[arg(long = "plan-file")]
    pub plan_file: Option<PathBuf>,
}

/// `shelfbot validate DOMAIN PROBLEM PLAN`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// The domain file.
    pub domain: PathBuf,
    /// The problem file.
    pub problem: PathBuf,
    /// The plan file (IPC format).
    pub plan: PathBuf,
}

fn read(path: &Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// Runs `check`; returns the process exit code.
pub fn check(args: &CheckArgs) -> anyhow::Result<u8> {
    let dsrc = read(&args.domain)?;
    let dname = args.domain.display().to_string();
    let psrc = match &args.problem {
        Some(p) => Some((read(p)?, p.display().to_string())),
        None => None,
    };
    let diags = check_files(
        &dsrc,
        &dname,
        psrc.as_ref().map(|(s, n)| (s.as_str(), n.as_str())),
    );
    let mut diags = diags;
    if let Some((ps, pn)) = &psrc
        && diags.iter().all(|d| d.is_warning())
    {
        diags.extend(super::lint_grounded((&dsrc, &dname), (ps, pn)));
    }
    let errors = diags.iter().filter(|d| !d.is_warning()).count();
    let warnings = diags.len() - errors;
    for d in &diags {
        if d.is_warning() && args.no_warnings {
            continue;
        }
        eprintln!("{}", d.render());
    }
    println!(
        "{}: {errors} error{}, {warnings} warning{}",
        match &psrc {
            Some((_, n)) => format!("{dname} + {n}"),
            None => dname.clone(),
        },
        if errors == 1 { "" } else { "s" },
        if warnings == 1 { "" } else { "s" }
    );
    Ok(if errors > 0 {
        EXIT_INPUT_ERROR
    } else {
        EXIT_OK
    })
}

fn load(
    domain: &Path,
    problem: &Path,
) -> anyhow::Result<Result<(super::ast::Domain, super::ast::Problem), u8>> {
    let dsrc = read(domain)?;
    let psrc = read(problem)?;
    let d = match parse_domain(&dsrc, &domain.display().to_string()) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("{}", e.render());
            return Ok(Err(EXIT_INPUT_ERROR));
        }
    };
    let pname = problem.display().to_string();
    let p = match parse_problem(&psrc, &pname) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{}", e.render());
            return Ok(Err(EXIT_INPUT_ERROR));
        }
    };
    if let Err(e) = super::check_problem(&d, &p, &psrc, &pname) {
        eprintln!("{}", e.render());
        return Ok(Err(EXIT_INPUT_ERROR));
    }
    Ok(Ok((d, p)))
}

/// Runs `plan`; returns the process exit code.
pub fn plan(args: &PlanArgs) -> anyhow::Result<u8> {
    let (d, p) = match load(&args.domain, &args.problem)? {
        Ok(x) => x,
        Err(code) => return Ok(code),
    };
    let heuristic = args.heuristic.clone().unwrap_or_else(|| {
        if args.search == SearchKind::LazyGbfs {
            "ff+lmcount".into()
        } else {
            "ff".into()
        }
    });
    if !known_heuristics(&heuristic) {
        return Ok(EXIT_INPUT_ERROR);
    }
    let config = PlannerConfig {
        search: args.search,
        heuristic,
        weight: args.weight,
        timeout: args
            .timeout
            .filter(|t| t.is_finite() && *t >= 0.0)
            .map(Duration::from_secs_f64),
        memory_limit_mb: args.memory_limit,
        lifo_ties: args.lifo,
        stall_expansions: Some(args.stall_expansions).filter(|&n| n > 0),
        ..PlannerConfig::default()
    };
    let anytime = config.search == SearchKind::Anytime;
    let mut write_error = None;
    let mut on_plan = |plan: &super::Plan, imp: &super::Improvement| {
        if !anytime {
            return;
        }
        println!(
            "; plan found: cost {}, {} steps, {:.1} ms, by {}",
            imp.cost, imp.length, imp.at_ms, imp.config
        );
        // the best plan so far is on disk at once: a run stopped later keeps it
        if let Some(f) = &args.plan_file
            && let Err(e) = write_atomically(f, &plan.to_ipc())
        {
            write_error.get_or_insert(e);
        }
    };
    let result = match Planner::new(config).plan_with(&d, &p, &mut on_plan) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(EXIT_INPUT_ERROR);
        }
    };
    if let Some(e) = write_error {
        return Err(e);
    }
    print_result(&result, args.plan_file.as_deref())
}

/// Whether every `+`-joined name of `heuristic` is registered; prints the known ones when
/// not.
fn known_heuristics(heuristic: &str) -> bool {
    let registry = super::heuristic::REGISTRY;
    let Some(bad) = heuristic
        .split('+')
        .map(str::trim)
        .find(|h| !registry.iter().any(|r| r.name == *h))
    else {
        return true;
    };
    eprintln!(
        "error: unknown heuristic `{}`; known:\n{}",
        bad,
        registry
            .iter()
            .map(|r| format!("  {:10} {}", r.name, r.doc))
            .collect::<Vec<_>>()
            .join("\n")
    );
    false
}

/// Prints the plan (also to `plan_file`) or why there is none, then the statistics;
/// returns the exit code.
fn print_result(result: &super::PlanResult, plan_file: Option<&Path>) -> anyhow::Result<u8> {
    let code = match &result.outcome {
        PlanOutcome::Found(plan) => {
            let text = plan.to_ipc();
            print!("{text}");
            if let Some(f) = plan_file {
                write_atomically(f, &text)?;
            }
            EXIT_OK
        }
        PlanOutcome::Unsolvable => {
            println!("; no plan: the task is unsolvable");
            EXIT_UNSOLVABLE
        }
        PlanOutcome::LimitReached => {
            println!("; no plan: time or memory limit reached");
            EXIT_LIMIT
        }
    };
    println!("{}", result.stats);
    Ok(code)
}

/// Writes `text` to `path` through a temporary file in the same folder and a rename, so
/// that a reader never sees half a plan.
fn write_atomically(path: &Path, text: &str) -> anyhow::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// Runs `validate`; returns the process exit code.
pub fn validate(args: &ValidateArgs) -> anyhow::Result<u8> {
    let (d, p) = match load(&args.domain, &args.problem)? {
        Ok(x) => x,
        Err(code) => return Ok(code),
    };
    let text = read(&args.plan)?;
    let steps = match PlanStep::parse_plan(&text) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{}: {e}", args.plan.display());
            return Ok(EXIT_INPUT_ERROR);
        }
    };
    let report = match Validator::validate(&d, &p, &steps) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(EXIT_INPUT_ERROR);
        }
    };
    match report.failed_step {
        Some(i) => println!(
            "{}: step {} {} fails: unmet {}",
            args.plan.display(),
            i + 1,
            steps[i],
            report.unmet.join(", ")
        ),
        None if !report.valid => println!(
            "{}: goal not reached; unmet goal facts: {}",
            args.plan.display(),
            report.unmet_goals.join(", ")
        ),
        None => println!(
            "{}: plan valid ({} steps, cost {})",
            args.plan.display(),
            steps.len(),
            report.cost
        ),
    }
    Ok(if report.valid {
        EXIT_OK
    } else {
        EXIT_INPUT_ERROR
    })
}
