//! RTDE package decoding: no byte string may panic, and whatever decodes re-encodes to a
//! canonical form that decodes to the same thing (compared as bytes, so NaN frequencies pass).
#![no_main]
use libfuzzer_sys::fuzz_target;
use shelfbot::drivers::rtde::package::{self, Reply, Request};
use shelfbot::drivers::rtde::value::{decode_values, decode_values_into, VarType};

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
    // The borrowed data path agrees with the owning one.
    match (package::data_fields(data), Reply::decode(data)) {
        (Ok(Some((id, fields))), Ok(Reply::Data(d))) => {
            assert_eq!((id, fields), (d.recipe_id, d.payload.as_slice()));
        }
        (Ok(Some(_)), other) => panic!("data_fields accepted what Reply::decode gave {other:?}"),
        _ => {}
    }
    // Data payloads against a recipe chosen by the first bytes; the reusing decoder agrees,
    // and what decodes re-encodes to the same bytes.
    if let Some((sel, rest)) = data.split_first() {
        let types: Vec<VarType> = (0..(sel % 8)).map(|i| VarType::ALL[((sel >> 3) as usize + i as usize) % 10]).collect();
        let owned = decode_values(&types, rest);
        let mut reused = Vec::new();
        let r = decode_values_into(&types, rest, &mut reused);
        assert_eq!(owned.is_ok(), r.is_ok());
        if let Ok(values) = owned {
            // Compared as bytes (NaN != NaN as values).
            let (mut a, mut b) = (Vec::new(), Vec::new());
            shelfbot::drivers::rtde::value::encode_values(&values, &mut a);
            shelfbot::drivers::rtde::value::encode_values(&reused, &mut b);
            assert_eq!(a, b);
            let mut out = Vec::new();
            if package::encode_data_into(7, values.iter().copied(), &mut out).is_ok() {
                assert_eq!(package::data_fields(&out).expect("own package"), Some((7, rest)));
            }
        }
    }
});
