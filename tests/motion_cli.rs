//! `shelfbot ik | fk | traj` as a script would call them.

#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once

use assert_cmd::Command;

fn run(sub: &str, input: &str) -> (i32, Vec<serde_json::Value>) {
    let out = Command::cargo_bin("shelfbot")
        .unwrap()
        .arg(sub)
        .write_stdin(input)
        .output()
        .unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (out.status.code().unwrap(), lines)
}

#[test]
fn fk_then_ik_round_trips() {
    let (code, fk) = run(
        "fk",
        "{\"q\":[0,0,0,0,0,0]}\n{\"q\":[0.3,-1.2,1.4,-1.7,-1.57,0.2]}\n",
    );
    assert_eq!(code, 0);
    let home: Vec<f64> = serde_json::from_value(fk[0]["pose"].clone()).unwrap();
    assert!(
        (home[0] + 0.8172).abs() < 1e-12
            && (home[1] + 0.2329).abs() < 1e-12
            && (home[2] - 0.0628).abs() < 1e-12
    );
    let pose = fk[1]["pose"].clone();
    let (code, ik) = run("ik", &format!("{{\"pose\":{pose},\"current\":[0.3,-1.2,1.4,-1.7,-1.57,0.2]}}\n{{\"pose\":[2,0,0,0,0,0]}}\n"));
    assert_eq!(code, 0);
    let sols: Vec<Vec<f64>> = serde_json::from_value(ik[0]["solutions"].clone()).unwrap();
    assert_eq!(sols.len(), 8);
    let want = [0.3, -1.2, 1.4, -1.7, -1.57, 0.2];
    assert!(sols[0].iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9));
    // Out of reach: no solutions, not an error.
    assert_eq!(ik[1]["solutions"].as_array().unwrap().len(), 0);
}

#[test]
fn traj_prints_durations_and_flags_bad_lines() {
    let ok = "{\"q0\":[0,0,0,0,0,0],\"q1\":[1,0,0,0,0,0],\"vmax\":[1,1,1,1,1,1],\"amax\":[1,1,1,1,1,1],\"jmax\":[1,1,1,1,1,1]}";
    let (code, out) = run("traj", &format!("{ok}\nnot json\n"));
    assert_eq!(code, 1);
    let d = out[0]["duration"].as_f64().unwrap();
    assert!((d - 2.0 * 2f64.powf(2.0 / 3.0)).abs() < 1e-9);
    assert!(out[1]["error"].as_str().unwrap().starts_with("line 2:"));
}
