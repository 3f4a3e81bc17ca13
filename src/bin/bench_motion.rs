//! Motion benchmarks: analytic IK, numeric IK success within 5 ms, 6-DoF trajectory calculation.
//!
//! May depend on: the library's `kinematics`, `math` and `skills::motion`.
//!
//! Run optimised: `cargo run --release --bin bench_motion [-- --quick]`. Seeds are fixed
//! (`Pcg64Mcg`), so the inputs are identical on every run; prints a Markdown table.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use shelfbot::kinematics::{ur5e, JointLimits};
use shelfbot::math::{pose_error, Joints};
use shelfbot::skills::motion::numeric::{NumericIk, NumericIkOptions};
use shelfbot::skills::motion::trajectory::{plan_move, JointState, MoveRequest};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn random_joints(rng: &mut Pcg64Mcg, l: &JointLimits) -> Joints {
    let mut q = [0.0; 6];
    for (j, v) in q.iter_mut().enumerate() {
        *v = rng.random_range(l.min_position[j]..l.max_position[j]);
    }
    q
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The analytic IK's figures: timing, solutions per pose, exactness.
struct AnalyticIk {
    n: usize,
    reps: usize,
    ik_us: f64,
    fk_us: f64,
    solutions: usize,
    worst: (f64, f64),
    original_first: usize,
}

/// Analytic IK, all solutions, on random configurations (seed 5).
fn bench_analytic_ik(quick: bool, l: &JointLimits) -> AnalyticIk {
    let n = if quick { 1_000 } else { 10_000 };
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let qs: Vec<Joints> = (0..n).map(|_| random_joints(&mut rng, l)).collect();
    let poses: Vec<_> = qs.iter().map(ur5e::fk).collect();
    let mut worst = (0.0f64, 0.0f64);
    let mut original_first = 0;
    let mut solutions = 0;
    for (q, p) in qs.iter().zip(&poses) {
        let s = ur5e::ik(p, q);
        solutions += s.len();
        for x in &s {
            let (dt, dr) = pose_error(&ur5e::fk(x), p);
            worst = (worst.0.max(dt), worst.1.max(dr));
        }
        if s.first()
            .map(|f| shelfbot::math::joints_max_diff(f, q) <= 1e-6)
            == Some(true)
        {
            original_first += 1;
        }
    }
    let reps = if quick { 3 } else { 10 };
    let mut per_pose = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        for (q, p) in qs.iter().zip(&poses) {
            black_box(ur5e::ik(black_box(p), q));
        }
        per_pose.push(t0.elapsed().as_secs_f64() * 1e6 / n as f64);
    }
    let mut fk_t = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        for q in &qs {
            black_box(ur5e::fk(black_box(q)));
        }
        fk_t.push(t0.elapsed().as_secs_f64() * 1e6 / n as f64);
    }
    AnalyticIk {
        n,
        reps,
        ik_us: median(&mut per_pose),
        fk_us: median(&mut fk_t),
        solutions,
        worst,
        original_first,
    }
}

/// Numeric IK (k chain + LM, random restarts), 5 ms budget, random targets and seeds (seed 6):
/// `(cases, successes within the budget, median us, median attempts)`.
fn bench_numeric_ik(quick: bool, l: &JointLimits) -> anyhow::Result<(usize, usize, f64, f64)> {
    let n = if quick { 200 } else { 1_000 };
    let solver = NumericIk::ur5e()?;
    let mut rng = Pcg64Mcg::seed_from_u64(6);
    let mut ok = 0;
    let mut times = Vec::new();
    let mut attempts = Vec::new();
    for i in 0..n {
        let target = ur5e::fk(&random_joints(&mut rng, l));
        let mut seed = [0.0; 6];
        for s in seed.iter_mut() {
            *s = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        }
        let opts = NumericIkOptions {
            timeout: Duration::from_millis(5),
            seed: i as u64,
            ..Default::default()
        };
        let t0 = Instant::now();
        let r = solver.solve(&target, &seed, &opts);
        let el = t0.elapsed();
        if let Ok(sol) = r {
            if el <= Duration::from_millis(5) {
                ok += 1;
            }
            attempts.push(sol.attempts as f64);
        }
        times.push(el.as_secs_f64() * 1e6);
    }
    Ok((n, ok, median(&mut times), median(&mut attempts)))
}

/// The 1,000 random cases of the ruckig fixture as requests.
fn trajectory_cases() -> anyhow::Result<Vec<MoveRequest>> {
    let text = include_str!("../../tests/fixtures/motion/ruckig_6dof.jsonl");
    let mut reqs = Vec::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line)?;
        let g = |k: &str| -> anyhow::Result<Joints> { Ok(serde_json::from_value(v[k].clone())?) };
        reqs.push(MoveRequest {
            start: JointState {
                q: g("q0")?,
                qd: g("v0")?,
                qdd: g("a0")?,
            },
            target: JointState {
                q: g("q1")?,
                qd: g("v1")?,
                qdd: g("a1")?,
            },
            max_velocity: g("vmax")?,
            max_acceleration: g("amax")?,
            max_jerk: g("jmax")?,
            position_limits: None,
        });
    }
    Ok(reqs)
}

/// 6-DoF trajectories over `reqs`, `passes` times: `(median us, p99 us)`.
fn bench_trajectories(reqs: &[MoveRequest], passes: usize) -> (f64, f64) {
    let mut traj_t = Vec::new();
    for _ in 0..passes {
        for r in reqs {
            let t0 = Instant::now();
            let t = plan_move(black_box(r));
            traj_t.push(t0.elapsed().as_secs_f64() * 1e6);
            black_box(t.ok());
        }
    }
    let med = median(&mut traj_t);
    (med, percentile(&mut traj_t, 0.99))
}

fn main() -> anyhow::Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let l = JointLimits::default();
    let a = bench_analytic_ik(quick, &l);
    let (n_num, ok, num_med, num_att) = bench_numeric_ik(quick, &l)?;
    let reqs = trajectory_cases()?;
    let passes = if quick { 1 } else { 5 };
    let (traj_med, traj_p99) = bench_trajectories(&reqs, passes);

    let mode = if cfg!(debug_assertions) {
        "debug build (not representative)"
    } else {
        "release build"
    };
    println!(
        "Motion benchmarks ({mode}, {} cores available)",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    println!();
    println!("| benchmark | cases | result | target |");
    println!("| --- | --- | --- | --- |");
    println!("| analytic IK, all solutions | {} random configs, seed 5 | {:.2} us/pose (median of {} passes), {:.2} solutions/pose | <= 5 us |", a.n, a.ik_us, a.reps, a.solutions as f64 / a.n as f64);
    println!("| analytic IK exactness | {} | worst FK error {:.1e} m / {:.1e} rad; original first in {}/{} | 1e-9 |", a.n, a.worst.0, a.worst.1, a.original_first, a.n);
    println!("| FK | {} | {:.3} us/pose | - |", a.n, a.fk_us);
    println!("| numeric IK (k + LM, restarts), 5 ms budget | {n_num} random targets, random seeds, seed 6 | {:.1} % success, median {num_med:.0} us, median {num_att:.0} attempts | >= 99 % |", 100.0 * ok as f64 / n_num as f64);
    println!("| 6-DoF trajectory (rsruckig) | {} fixture cases x {passes} | median {traj_med:.2} us, p99 {traj_p99:.2} us | <= 10 us |", reqs.len());
    Ok(())
}
