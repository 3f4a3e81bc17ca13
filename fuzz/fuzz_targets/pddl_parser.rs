//! Arbitrary text into the PDDL parser and checker: it must never crash, and every error must
//! point inside the text.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for r in [
        shelfbot::planner::parse_domain(&text, "fuzz.pddl").map(|_| ()),
        shelfbot::planner::parse_problem(&text, "fuzz.pddl").map(|_| ()),
    ] {
        if let Err(e) = r {
            assert!(e.line() >= 1 && e.span().end as usize <= text.len());
            let _ = e.render();
        }
    }
    let _ = shelfbot::planner::check_files(&text, "fuzz.pddl", None);
});
