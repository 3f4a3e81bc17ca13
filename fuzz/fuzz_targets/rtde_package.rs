//! RTDE package decoding: no byte string may panic, and whatever decodes re-encodes to a
//! canonical form that decodes to the same thing (compared as bytes, so NaN frequencies pass).
#![no_main]
use libfuzzer_sys::fuzz_target;
use shelfbot::drivers::rtde::package::{self, Reply, Request};
use shelfbot::drivers::rtde::value::{decode_values, VarType};

fuzz_target!(|data: &[u8]| {
    let _ = package::check(data);
    if let Ok(r) = Request::decode(data) {
        if let Ok(b) = r.encode() {
            let again = Request::decode(&b).expect("canonical request decodes");
            assert_eq!(again.encode().expect("re-encodes"), b);
        }
    }
    if let Ok(r) = Reply::decode(data) {
        if let Ok(b) = r.encode() {
            let again = Reply::decode(&b).expect("canonical reply decodes");
            assert_eq!(again.encode().expect("re-encodes"), b);
        }
    }
    // Data payloads against a recipe chosen by the first bytes.
    if let Some((sel, rest)) = data.split_first() {
        let types: Vec<VarType> = (0..(sel % 8)).map(|i| VarType::ALL[((sel >> 3) as usize + i as usize) % 10]).collect();
        let _ = decode_values(&types, rest);
    }
});
