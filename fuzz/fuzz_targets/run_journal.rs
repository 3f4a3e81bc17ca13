//! A run journal (`journal.jsonl`) from arbitrary bytes: the reader must never crash, every
//! entry it returns comes from a complete line before the first bad one, and the good prefix
//! ends at a line end.
#![no_main]
use libfuzzer_sys::fuzz_target;
use shelfbot::pipeline::journal::parse;

fuzz_target!(|data: &[u8]| {
    let j = parse(data);
    let good = j.good_len as usize;
    assert!(good <= data.len());
    assert!(good == 0 || data[good - 1] == b'\n');
    if let Some(bad) = &j.bad {
        assert!(j.entries.iter().all(|(n, _)| *n < bad.line));
    }
});
