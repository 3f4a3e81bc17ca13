//! `shelfbot ik`, `shelfbot fk`, `shelfbot traj`: JSON lines in, JSON lines out.
//!
//! - `ik`: `{"pose":[x,y,z,rx,ry,rz]}` (UR axis-angle, metres, flange in the base frame; an
//!   optional `"current":[q1..q6]`, default zeros, orders the solutions nearest first) prints
//!   `{"solutions":[[q1..q6],...]}` (empty when unreachable).
//! - `fk`: `{"q":[q1..q6]}` prints `{"pose":[x,y,z,rx,ry,rz]}`.
//! - `traj`: `{"q0","v0","a0","q1","v1","a1","vmax","amax","jmax"}` (six numbers each; v/a
//!   default to zero) prints `{"duration":T}`.
//!
//! A line that cannot be parsed or solved prints `{"error":"..."}`; the exit code is then 1,
//! otherwise 0. Blank lines are skipped.
//!
//! May depend on: [`crate::kinematics`], [`crate::math`], the motion trajectory module.

use super::trajectory::{plan_move, JointState, MoveRequest};
use crate::kinematics::ur5e;
use crate::math::{pose_from_ur, pose_to_ur, Joints};
use serde::Deserialize;
use std::io::{BufRead, Write};

#[derive(Deserialize)]
struct IkIn {
    pose: [f64; 6],
    #[serde(default)]
    current: Joints,
}

#[derive(Deserialize)]
struct FkIn {
    q: Joints,
}

#[derive(Deserialize)]
struct TrajIn {
    q0: Joints,
    #[serde(default)]
    v0: Joints,
    #[serde(default)]
    a0: Joints,
    q1: Joints,
    #[serde(default)]
    v1: Joints,
    #[serde(default)]
    a1: Joints,
    vmax: Joints,
    amax: Joints,
    jmax: Joints,
}

/// Answers one `ik` line.
pub fn ik_line(line: &str) -> Result<serde_json::Value, String> {
    let inp: IkIn = serde_json::from_str(line).map_err(|e| e.to_string())?;
    if !inp
        .pose
        .iter()
        .chain(inp.current.iter())
        .all(|x| x.is_finite())
    {
        return Err("non-finite number".into());
    }
    let sols = ur5e::ik(&pose_from_ur(&inp.pose), &inp.current);
    Ok(serde_json::json!({ "solutions": sols }))
}

/// Answers one `fk` line.
pub fn fk_line(line: &str) -> Result<serde_json::Value, String> {
    let inp: FkIn = serde_json::from_str(line).map_err(|e| e.to_string())?;
    if !inp.q.iter().all(|x| x.is_finite()) {
        return Err("non-finite number".into());
    }
    Ok(serde_json::json!({ "pose": pose_to_ur(&ur5e::fk(&inp.q)) }))
}

/// Answers one `traj` line.
pub fn traj_line(line: &str) -> Result<serde_json::Value, String> {
    let i: TrajIn = serde_json::from_str(line).map_err(|e| e.to_string())?;
    let req = MoveRequest {
        start: JointState {
            q: i.q0,
            qd: i.v0,
            qdd: i.a0,
        },
        target: JointState {
            q: i.q1,
            qd: i.v1,
            qdd: i.a1,
        },
        max_velocity: i.vmax,
        max_acceleration: i.amax,
        max_jerk: i.jmax,
        position_limits: None,
    };
    let t = plan_move(&req).map_err(|e| e.to_string())?;
    Ok(serde_json::json!({ "duration": t.duration() }))
}

fn run_lines(f: fn(&str) -> Result<serde_json::Value, String>) -> anyhow::Result<u8> {
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut code = 0;
    for (n, line) in stdin.lock().lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let v = match f(&line) {
            Ok(v) => v,
            Err(e) => {
                tracing::warn!(line = n + 1, error = %e, "bad input line");
                code = 1;
                serde_json::json!({ "error": format!("line {}: {e}", n + 1) })
            }
        };
        writeln!(out, "{v}")?;
    }
    out.flush()?;
    Ok(code)
}

/// Runs `ik` on stdin/stdout; returns the process exit code.
pub fn ik() -> anyhow::Result<u8> {
    run_lines(ik_line)
}

/// Runs `fk` on stdin/stdout; returns the process exit code.
pub fn fk() -> anyhow::Result<u8> {
    run_lines(fk_line)
}

/// Runs `traj` on stdin/stdout; returns the process exit code.
pub fn traj() -> anyhow::Result<u8> {
    run_lines(traj_line)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_round_trip() {
        let p = fk_line(r#"{"q":[0.3,-1.2,1.4,-1.7,-1.57,0.2]}"#).unwrap();
        let pose = p["pose"].clone();
        let s = ik_line(&format!(
            r#"{{"pose":{pose},"current":[0.3,-1.2,1.4,-1.7,-1.57,0.2]}}"#
        ))
        .unwrap();
        let first: Vec<f64> = serde_json::from_value(s["solutions"][0].clone()).unwrap();
        assert!((first[1] + 1.2).abs() < 1e-9);
        assert!(ik_line("{").is_err());
        assert!(traj_line(r#"{"q0":[0,0,0,0,0,0],"q1":[1,0,0,0,0,0],"vmax":[1,1,1,1,1,1],"amax":[1,1,1,1,1,1],"jmax":[1,1,1,1,1,1]}"#).is_ok());
    }
}
