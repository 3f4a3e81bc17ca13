//! A domain and a problem split from the input at the first NUL byte: parsing, checking and
//! grounding (with small limits) must never crash.
#![no_main]
use libfuzzer_sys::fuzz_target;
use shelfbot::planner::{ground, parse_domain, parse_problem, GroundLimits};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let (d, p) = text.split_once('\0').unwrap_or((&text, ""));
    let (Ok(d), Ok(p)) = (parse_domain(d, "d.pddl"), parse_problem(p, "p.pddl")) else {
        return;
    };
    if shelfbot::planner::check_problem(&d, &p, "", "p.pddl").is_err() {
        return;
    }
    let limits = GroundLimits { max_ops: 10_000, max_dnf: 1_000 };
    if let Ok(task) = ground(&d, &p, limits) {
        let sim_ok = shelfbot::planner::Simulator::new(&d, &p).is_ok();
        assert!(sim_ok || task.ops.len() > 10_000);
    }
});
