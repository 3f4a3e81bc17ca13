use super::*;
use proptest::prelude::*;

fn entries() -> Vec<Entry> {
    vec![
        Entry::Start {
            format: FORMAT,
            shelfbot: "0.1.0".into(),
            scenario: "s".into(),
            digest: "00ff".into(),
            driver: "mock".into(),
            resumed: false,
        },
        Entry::Plan {
            steps: vec!["(move r a b)".into()],
            cost: 3.0,
        },
        Entry::ActionStart {
            plan: 0,
            action: "(move r a b)".into(),
            args: vec!["r".into(), "a".into(), "b".into()],
        },
        Entry::Interrupted {
            signal: "SIGINT".into(),
        },
    ]
}

fn text(es: &[Entry]) -> String {
    es.iter()
        .map(|e| serde_json::to_string(e).unwrap() + "\n")
        .collect()
}

#[test]
fn complete_lines_read_back_in_order_with_their_numbers() {
    let es = entries();
    let j = parse(text(&es).as_bytes());
    assert_eq!(j.bad, None);
    assert_eq!(
        j.entries.iter().map(|(n, _)| *n).collect::<Vec<_>>(),
        [1, 2, 3, 4]
    );
    assert_eq!(
        j.entries.into_iter().map(|(_, e)| e).collect::<Vec<_>>(),
        es
    );
}

#[test]
fn a_corrupt_middle_line_is_reported_and_the_lines_before_it_are_used() {
    let es = entries();
    let mut t = text(&es[..2]);
    t.push_str("{\"event\":\"plan\",\"steps\":[1,2]}\n");
    t.push_str(&text(&es[2..]));
    let j = parse(t.as_bytes());
    assert_eq!(j.entries.len(), 2);
    let bad = j.bad.unwrap();
    assert_eq!(bad.line, 3);
    assert!(bad.problem.starts_with("corrupt"), "{}", bad.problem);
    assert_eq!(bad.dropped_after, 2);
    assert_eq!(j.good_len as usize, text(&es[..2]).len());
    assert!(bad.to_string().contains("line 3"), "{bad}");
}

#[test]
fn a_complete_looking_last_line_without_newline_counts_as_truncated() {
    let es = entries();
    let t = text(&es);
    let j = parse(&t.as_bytes()[..t.len() - 1]);
    assert_eq!(j.entries.len(), 3);
    let bad = j.bad.unwrap();
    assert_eq!((bad.line, bad.dropped_after), (4, 0));
    assert!(bad.problem.starts_with("truncated"), "{}", bad.problem);
}

#[test]
fn blank_lines_and_crlf_are_accepted_and_invalid_utf8_is_reported() {
    let es = entries();
    let t = text(&es[..1]).replace('\n', "\r\n") + "\n" + &text(&es[1..2]);
    let j = parse(t.as_bytes());
    assert_eq!((j.entries.len(), j.bad.clone()), (2, None));
    assert_eq!(j.entries[1].0, 3);
    let mut b = text(&es[..1]).into_bytes();
    b.extend_from_slice(b"\xff\xfe\n");
    let j = parse(&b);
    assert_eq!(j.entries.len(), 1);
    assert!(j.bad.unwrap().problem.contains("UTF-8"));
}

#[test]
fn the_writer_appends_and_a_resumed_writer_cuts_the_torn_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(FILE_NAME);
    let es = entries();
    let w = Writer::create(&p).unwrap();
    for e in &es[..3] {
        w.append(e);
    }
    drop(w);
    // a torn write after the third line
    let mut bytes = std::fs::read(&p).unwrap();
    bytes.extend_from_slice(b"{\"event\":\"inter");
    std::fs::write(&p, &bytes).unwrap();
    let j = read(&p).unwrap();
    assert_eq!(j.entries.len(), 3);
    assert_eq!(j.bad.as_ref().unwrap().line, 4);
    let w = Writer::resume(&p, j.good_len, 0).unwrap();
    w.append(&es[3]);
    let j = read(&p).unwrap();
    assert_eq!(j.bad, None);
    assert_eq!(
        j.entries.into_iter().map(|(_, e)| e).collect::<Vec<_>>(),
        es
    );
}

fn entry() -> impl Strategy<Value = Entry> {
    let name = "[a-z0-9() \\-\"\\\\é]{0,12}";
    prop_oneof![
        (name, name, any::<bool>()).prop_map(|(s, d, resumed)| Entry::Start {
            format: FORMAT,
            shelfbot: "0.1.0".into(),
            scenario: s,
            digest: d,
            driver: "mock".into(),
            resumed,
        }),
        // serde_json (without `float_roundtrip`) may read a float back one ulp off; plan
        // costs are whole centimetres, quarters are exact
        (
            proptest::collection::vec(name, 0..4),
            -4_000_000i64..4_000_000
        )
            .prop_map(|(steps, c)| Entry::Plan {
                steps,
                cost: c as f64 / 4.0
            }),
        (0usize..9, name, proptest::collection::vec(name, 0..4))
            .prop_map(|(plan, action, args)| Entry::ActionStart { plan, action, args }),
        name.prop_map(|signal| Entry::Interrupted { signal }),
        (any::<bool>(), proptest::option::of(name))
            .prop_map(|(success, reason)| Entry::Finished { success, reason }),
    ]
}

proptest! {
    /// Any bytes: no panic, every entry comes from a complete line before the bad one.
    #[test]
    fn any_bytes_parse_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let j = parse(&bytes);
        let lines = bytes.split_inclusive(|b| *b == b'\n').count();
        prop_assert!(j.good_len as usize <= bytes.len());
        prop_assert!(bytes[..j.good_len as usize].is_empty() || bytes[j.good_len as usize - 1] == b'\n');
        if let Some(bad) = &j.bad {
            prop_assert!(bad.line >= 1 && bad.line <= lines);
            prop_assert_eq!(bad.line + bad.dropped_after, lines);
            prop_assert!(j.entries.iter().all(|(n, _)| *n < bad.line));
        }
    }

    /// A journal cut at any byte: exactly the lines complete before the cut are read, and a
    /// cut inside a line reports that line as truncated.
    #[test]
    fn a_journal_cut_anywhere_keeps_every_complete_line(
        es in proptest::collection::vec(entry(), 0..8),
        cut in 0.0f64..=1.0,
    ) {
        let t = text(&es);
        let at = ((t.len() as f64) * cut) as usize;
        let bytes = &t.as_bytes()[..at];
        let complete = bytes.iter().filter(|b| **b == b'\n').count();
        let j = parse(bytes);
        let got: Vec<Entry> = j.entries.iter().map(|(_, e)| e.clone()).collect();
        prop_assert_eq!(&got[..], &es[..complete]);
        prop_assert_eq!(j.good_len as usize, t.as_bytes()[..at].iter().rposition(|b| *b == b'\n').map_or(0, |p| p + 1));
        match &j.bad {
            None => prop_assert!(at == 0 || bytes[at - 1] == b'\n'),
            Some(bad) => {
                prop_assert_eq!(bad.line, complete + 1);
                prop_assert!(bad.problem.starts_with("truncated"), "{}", bad.problem);
            }
        }
    }

    /// One byte of a complete journal replaced: no panic, and the entries read are a prefix of
    /// what was written (or the changed line still parses).
    #[test]
    fn a_flipped_byte_never_panics_and_reads_a_prefix(
        es in proptest::collection::vec(entry(), 1..6),
        pos in 0.0f64..1.0,
        byte in any::<u8>(),
    ) {
        let mut b = text(&es).into_bytes();
        let k = ((b.len() as f64) * pos) as usize;
        b[k] = byte;
        let j = parse(&b);
        let hit_line = b[..k].iter().filter(|c| **c == b'\n').count() + 1;
        for (n, e) in &j.entries {
            if *n < hit_line {
                prop_assert_eq!(e, &es[n - 1]);
            }
        }
    }
}

#[test]
fn a_failed_write_is_kept_for_the_report_and_does_not_stop_the_writer() {
    // /dev/full takes the open and refuses every write (ENOSPC)
    let Ok(w) = Writer::create(Path::new("/dev/full")) else {
        return;
    };
    assert_eq!(w.error(), None);
    w.append(&entries()[0]);
    w.append(&entries()[1]);
    let e = w.error().expect("the write failed");
    assert!(e.to_lowercase().contains("space"), "{e}");
}
