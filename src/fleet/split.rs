//! Splitting the goals between the robots: the goals are bundled (the goals of the items that
//! leave one row, merged with the bundles they must make room in), then given out by a
//! sequential auction — each round every robot bids for every bundle left its finishing time
//! with that bundle added, plus a price for each shelf it would share with another robot; the
//! lowest bid wins — or, for comparison, round-robin.
//!
//! Costs are the domain's units, 0.02 s of robot time each: the arm actions as the domain
//! prices them (pick-up and put-down 300 each, realign 450) and drives calibrated on the mock
//! ([`bundle_cost`]).
//!
//! May depend on: world, scenario (its tests load one).

use crate::world::World;
use std::collections::BTreeMap;

/// Robot seconds per cost unit (a centimetre at 0.5 m/s).
pub const SECONDS_PER_UNIT: f64 = 0.02;

/// One goal fact `(predicate, args)`.
pub type GoalFact = (String, Vec<String>);

/// A bundle: goals that one robot does together.
#[derive(Debug, Clone, PartialEq)]
pub struct Bundle {
    /// The goal facts.
    pub goal: Vec<GoalFact>,
    /// Moves `(item, from, to)` (from == to: stood up where it is).
    pub moves: Vec<(String, String, String)>,
}

/// Who does which bundle.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// Robot id -> bundle indices, in order.
    pub shares: BTreeMap<String, Vec<usize>>,
    /// Estimated makespan (robot seconds), the drives home included.
    pub estimate_s: f64,
}

/// How to split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Sequential auction on the estimated finishing time.
    Auction,
    /// Bundle k to robot k mod n.
    RoundRobin,
}

/// Bundles the goal facts: `(item-at i l)` moves i from where `location` says it is to l,
/// `(aligned i)` stands it up where it is; goals whose items leave the same row are one
/// bundle (one anomaly is one row), except that items taken from the backroom `buffer` are
/// bundled by the row they go to (restocking one row is one anomaly: all the buffer's stock in
/// one bundle would load one robot with every restock); and when the bundles together bring
/// more items into a row than it has free slots (`free`), the bundles that bring items into
/// it or take items out of it are merged.
///
/// ```
/// use shelfbot::fleet::split::bundles;
/// use std::collections::BTreeMap;
/// let fact = |p: &str, a: &[&str]| (p.to_string(), a.iter().map(|s| s.to_string()).collect());
/// let goal = [fact("item-at", &["a", "r1"]), fact("item-at", &["b", "r2"])];
/// let location = BTreeMap::from([("a".into(), "backroom".into()), ("b".into(), "backroom".into())]);
/// let free = BTreeMap::from([("r1".into(), 2), ("r2".into(), 2)]);
/// // two restocked rows: two bundles, though both leave the backroom
/// assert_eq!(bundles(&goal, &location, &free, "backroom").len(), 2);
/// ```
pub fn bundles(
    goal: &[GoalFact],
    location: &BTreeMap<String, String>,
    free: &BTreeMap<String, usize>,
    buffer: &str,
) -> Vec<Bundle> {
    let mut by_row: BTreeMap<String, Bundle> = BTreeMap::new();
    for g in goal {
        let Some(item) = g.1.first() else { continue };
        let from = location.get(item).cloned().unwrap_or_default();
        let to = match g.0.as_str() {
            "item-at" => g.1.get(1).cloned().unwrap_or_default(),
            _ => from.clone(),
        };
        let key = if from == buffer {
            format!("{from}->{to}")
        } else {
            from.clone()
        };
        let b = by_row.entry(key).or_insert(Bundle {
            goal: vec![],
            moves: vec![],
        });
        b.goal.push(g.clone());
        if !b.moves.iter().any(|m| &m.0 == item) {
            b.moves.push((item.clone(), from, to));
        }
    }
    let mut list: Vec<(String, Bundle)> = by_row.into_iter().collect();
    loop {
        let merge = find_merge(&list, free);
        let Some((a, b)) = merge else { break };
        let (_, taken) = list.remove(b.max(a));
        let keep = &mut list[b.min(a)].1;
        keep.goal.extend(taken.goal);
        keep.moves.extend(taken.moves);
    }
    list.into_iter().map(|(_, b)| b).collect()
}

/// Two bundles to merge: together the bundles bring into a row more items than it has free
/// slots, so the room they count on is made by the bundles that take items out of it: those
/// and the ones bringing items in go to one robot.
fn find_merge(list: &[(String, Bundle)], free: &BTreeMap<String, usize>) -> Option<(usize, usize)> {
    let mut incoming: BTreeMap<&str, usize> = BTreeMap::new();
    for (_, b) in list {
        for m in b.moves.iter().filter(|m| m.1 != m.2) {
            *incoming.entry(m.2.as_str()).or_default() += 1;
        }
    }
    for (row, n) in incoming {
        if free.get(row).copied().unwrap_or(0) >= n {
            continue;
        }
        let touching: Vec<usize> = list
            .iter()
            .enumerate()
            .filter(|(_, (_, b))| {
                b.moves
                    .iter()
                    .any(|m| m.1 != m.2 && (m.1 == row || m.2 == row))
            })
            .map(|(k, _)| k)
            .collect();
        if touching.len() > 1 {
            return Some((touching[0], touching[1]));
        }
    }
    None
}

/// Fixed cost of a drive (units): stowing the arm, turning, accelerating (about 3 s).
pub const DRIVE_FIXED: f64 = 150.0;
/// Drives follow the grid around the shelves: the straight line times this.
pub const DRIVE_DETOUR: f64 = 1.5;

/// Estimated cost (units) of `b` for a robot at `at`; returns the cost and where it ends.
/// A drive costs [`DRIVE_FIXED`] plus [`DRIVE_DETOUR`] times the straight line between the
/// stand points (calibrated on the mock: the domain's own costs count the straight line only).
pub fn bundle_cost(world: &World, at: &str, b: &Bundle) -> (f64, String) {
    let d = |a: &str, c: &str| drive_cost(world, a, c, 10.0);
    let mut here = at.to_string();
    let mut cost = 0.0;
    for (_, from, to) in &b.moves {
        cost += d(&here, from);
        if from == to {
            cost += 450.0;
        } else {
            cost += 300.0 + d(from, to) + 300.0;
        }
        here = to.clone();
    }
    (cost, here)
}

/// Splits `bundles` between `robots` (id, start location) by `method`.
///
/// ```
/// use shelfbot::fleet::split::{split, Bundle, Method};
/// let s = shelfbot::scenario::Scenario::load("scenarios/fleet_three_robots.yaml").unwrap();
/// let robots: Vec<(String, String)> = s.spec.robots.iter()
///     .map(|r| (r.id.clone(), format!("{}-start", r.id))).collect();
/// let a = split(&s.world, &robots, &[], Method::Auction);
/// assert_eq!(a.estimate_s, 0.0);
/// ```
pub fn split(
    world: &World,
    robots: &[(String, String)],
    bundles: &[Bundle],
    method: Method,
) -> Assignment {
    let mut shares: BTreeMap<String, Vec<usize>> =
        robots.iter().map(|(r, _)| (r.clone(), vec![])).collect();
    let mut finish: Vec<f64> = vec![0.0; robots.len()];
    let mut at: Vec<String> = robots.iter().map(|(_, s)| s.clone()).collect();
    if robots.is_empty() {
        return Assignment {
            shares,
            estimate_s: 0.0,
        };
    }
    let mut left: Vec<usize> = (0..bundles.len()).collect();
    let mut visits: Vec<Vec<(i64, i64)>> = vec![Vec::new(); robots.len()];
    let mut seqs: Vec<Vec<usize>> = vec![Vec::new(); robots.len()];
    let mut turn = 0;
    while !left.is_empty() {
        let (k, bi) = match method {
            Method::RoundRobin => {
                turn += 1;
                ((turn - 1) % robots.len(), 0)
            }
            Method::Auction => lowest_bid(world, &finish, &at, bundles, &left, &visits),
        };
        let b = left.remove(bi);
        visits[k].extend(stands(world, &bundles[b]));
        let (cost, end) = bundle_cost(world, &at[k], &bundles[b]);
        finish[k] += cost;
        at[k] = end;
        seqs[k].push(b);
    }
    if method == Method::Auction {
        improve(world, robots, bundles, &mut seqs);
    }
    let estimate = plan_cost(world, robots, bundles, &seqs).0;
    for (k, (r, _)) in robots.iter().enumerate() {
        if let Some(s) = shares.get_mut(r) {
            *s = seqs[k].clone();
        }
    }
    Assignment {
        shares,
        estimate_s: estimate * SECONDS_PER_UNIT,
    }
}

/// Finishing time (units) of a robot that starts at `home`, does `seq` in order and drives
/// home.
fn finish_of(world: &World, home: &str, bundles: &[Bundle], seq: &[usize]) -> f64 {
    let mut here = home.to_string();
    let mut total = 0.0;
    for &b in seq {
        let (c, end) = bundle_cost(world, &here, &bundles[b]);
        total += c;
        here = end;
    }
    total + drive_cost(world, &here, home, 0.0)
}

/// A drive's cost (units) between two locations ([`DRIVE_FIXED`] plus [`DRIVE_DETOUR`] times
/// the straight line; `unknown` metres when the world has no distance for them); 0 in place.
fn drive_cost(world: &World, a: &str, b: &str, unknown: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    DRIVE_FIXED + DRIVE_DETOUR * world.distance(a, b).unwrap_or(unknown) * 100.0
}

/// The estimated makespan of `seqs` (units) and the objective the local search lowers: the
/// latest finish, each robot's counted with [`CONTENTION`] for every stand point it shares
/// with another robot, plus a thousandth of the total (so that of two splits with one makespan
/// the one with less driving wins).
fn plan_cost(
    world: &World,
    robots: &[(String, String)],
    bundles: &[Bundle],
    seqs: &[Vec<usize>],
) -> (f64, f64) {
    let visits: Vec<Vec<(i64, i64)>> = seqs
        .iter()
        .map(|s| s.iter().flat_map(|&b| stands(world, &bundles[b])).collect())
        .collect();
    let (mut makespan, mut objective, mut total) = (0.0f64, 0.0f64, 0.0);
    for (k, seq) in seqs.iter().enumerate() {
        let f = finish_of(world, &robots[k].1, bundles, seq);
        let mut own = visits[k].clone();
        own.sort_unstable();
        own.dedup();
        let shared = own
            .iter()
            .filter(|s| {
                visits
                    .iter()
                    .enumerate()
                    .any(|(j, v)| j != k && v.contains(s))
            })
            .count();
        makespan = makespan.max(f);
        objective = objective.max(f + CONTENTION * shared as f64);
        total += f;
    }
    (makespan, objective + total * 1e-3)
}

/// Local search on the auction's split: moves one bundle of the robot that finishes last to
/// any place in another robot's sequence, or swaps it with one of that robot's bundles,
/// while that lowers [`plan_cost`]'s objective (the greedy auction gives the last, large
/// bundles to whoever is free, which can leave one robot with twice the others' work).
fn improve(
    world: &World,
    robots: &[(String, String)],
    bundles: &[Bundle],
    seqs: &mut [Vec<usize>],
) {
    let mut best = plan_cost(world, robots, bundles, seqs).1;
    // evaluations at most (a large store: the auction's split, improved as far as this goes)
    let mut budget: usize = 200_000;
    while budget > 0 {
        let mut found: Option<(f64, Vec<Vec<usize>>)> = None;
        let mut consider = |cand: Vec<Vec<usize>>| {
            if budget == 0 {
                return;
            }
            budget -= 1;
            let c = plan_cost(world, robots, bundles, &cand).1;
            if c < best - 1e-6 && found.as_ref().is_none_or(|f| c < f.0) {
                found = Some((c, cand));
            }
        };
        for k in 0..seqs.len() {
            for (i, &b) in seqs[k].iter().enumerate() {
                for j in (0..seqs.len()).filter(|&j| j != k) {
                    // move b to every position of robot j
                    for p in 0..=seqs[j].len() {
                        let mut cand = seqs.to_vec();
                        cand[k].remove(i);
                        cand[j].insert(p, b);
                        consider(cand);
                    }
                    // swap b with each of robot j's bundles
                    for q in 0..seqs[j].len() {
                        let mut cand = seqs.to_vec();
                        cand[k][i] = seqs[j][q];
                        cand[j][q] = b;
                        consider(cand);
                    }
                }
                // reorder within the robot
                for p in 0..seqs[k].len() {
                    let mut cand = seqs.to_vec();
                    let x = cand[k].remove(i);
                    cand[k].insert(p, x);
                    consider(cand);
                }
            }
        }
        let Some((c, cand)) = found else { break };
        best = c;
        seqs.clone_from_slice(&cand);
    }
}

/// What a bundle costs a robot for every stand point it shares with another robot's
/// bundles (units, 20 s): two robots working at one shelf wait for each other. Measured on
/// seven generated 10-anomaly stores with 3 robots (docs/benchmarks.md, Fleet, second
/// session): 400 gave makespans of 0.36-0.51x one robot's, 1000 gave 0.32-0.46x, 2000 about
/// the same as 1000.
pub const CONTENTION: f64 = 1000.0;

/// The stand points a bundle visits (rows of one shelf share one), as grid-free keys.
fn stands(world: &World, b: &Bundle) -> Vec<(i64, i64)> {
    let key = |l: &str| {
        world.locations.get(l).map(|x| {
            (
                (x.stand[0] * 10.0).round() as i64,
                (x.stand[1] * 10.0).round() as i64,
            )
        })
    };
    let mut out: Vec<(i64, i64)> = Vec::new();
    for (_, from, to) in &b.moves {
        for k in [key(from), key(to)].into_iter().flatten() {
            if !out.contains(&k) {
                out.push(k);
            }
        }
    }
    out
}

/// The (robot, index into `left`) of the lowest bid: the robot's finishing time with the
/// bundle added, plus [`CONTENTION`] for each of the bundle's stand points another robot's
/// bundles visit too.
fn lowest_bid(
    world: &World,
    finish: &[f64],
    at: &[String],
    bundles: &[Bundle],
    left: &[usize],
    visits: &[Vec<(i64, i64)>],
) -> (usize, usize) {
    let mut best = (f64::INFINITY, 0, 0);
    for (k, f) in finish.iter().enumerate() {
        for (li, &b) in left.iter().enumerate() {
            let shared = stands(world, &bundles[b])
                .iter()
                .filter(|s| {
                    visits
                        .iter()
                        .enumerate()
                        .any(|(j, v)| j != k && v.contains(s))
                })
                .count();
            let bid = f + bundle_cost(world, &at[k], &bundles[b]).0 + CONTENTION * shared as f64;
            if bid < best.0 {
                best = (bid, k, li);
            }
        }
    }
    (best.1, best.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The example fleet scenario and its robots with their start locations.
    fn three_robots() -> (crate::scenario::Scenario, Vec<(String, String)>) {
        let s = crate::scenario::Scenario::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/fleet_three_robots.yaml"
        ))
        .unwrap();
        let robots = s
            .spec
            .robots
            .iter()
            .map(|r| (r.id.clone(), format!("{}-start", r.id)))
            .collect();
        (s, robots)
    }

    fn fact(p: &str, a: &[&str]) -> GoalFact {
        (p.into(), a.iter().map(|s| s.to_string()).collect())
    }

    #[test]
    fn goals_leaving_one_row_are_one_bundle() {
        let loc: BTreeMap<String, String> = [("a", "r1"), ("b", "r1"), ("c", "r2")]
            .map(|(i, l)| (i.into(), l.into()))
            .into();
        let free: BTreeMap<String, usize> = [("r3".to_string(), 5)].into();
        let g = [
            fact("item-at", &["a", "r3"]),
            fact("item-at", &["b", "r3"]),
            fact("aligned", &["c"]),
        ];
        let b = bundles(&g, &loc, &free, "buffer");
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].moves.len(), 2);
    }

    #[test]
    fn a_swap_between_full_rows_is_one_bundle() {
        let loc: BTreeMap<String, String> = [("a", "r1"), ("b", "r2")]
            .map(|(i, l)| (i.into(), l.into()))
            .into();
        let free = BTreeMap::new();
        let g = [fact("item-at", &["a", "r2"]), fact("item-at", &["b", "r1"])];
        assert_eq!(bundles(&g, &loc, &free, "buffer").len(), 1);
    }

    #[test]
    fn restocking_two_rows_from_the_buffer_is_two_bundles() {
        let loc: BTreeMap<String, String> = [("a", "buf"), ("b", "buf"), ("c", "buf")]
            .map(|(i, l)| (i.into(), l.into()))
            .into();
        let free: BTreeMap<String, usize> = [("r1".to_string(), 2), ("r2".to_string(), 2)].into();
        let g = [
            fact("item-at", &["a", "r1"]),
            fact("item-at", &["b", "r2"]),
            fact("item-at", &["c", "r1"]),
        ];
        let b = bundles(&g, &loc, &free, "buf");
        assert_eq!(b.len(), 2, "{b:?}");
        assert!(b.iter().any(|x| x.moves.len() == 2));
    }

    #[test]
    fn a_large_bundle_is_left_alone_on_its_robot() {
        let (s, robots) = three_robots();
        let rows: Vec<String> = s.world.rows.iter().map(|r| r.id.clone()).collect();
        let stand = |r: &str| s.world.locations[r].stand;
        // the small bundles at other shelves than the large one (no shared stand point)
        let others: Vec<String> = rows[1..]
            .iter()
            .filter(|r| stand(r) != stand(&rows[0]))
            .cloned()
            .collect();
        assert!(others.len() >= 3, "{rows:?}");
        // one row with eight realignments, then one realignment at each of three other rows,
        // for two robots: the greedy auction gives each robot a small bundle first and then
        // the large one to one of them
        let big = Bundle {
            goal: vec![],
            moves: (0..8)
                .map(|k| (format!("x{k}"), rows[0].clone(), rows[0].clone()))
                .collect(),
        };
        let mut list = vec![big];
        for r in &others[..3] {
            list.push(Bundle {
                goal: vec![],
                moves: vec![("y".into(), r.clone(), r.clone())],
            });
        }
        let a = split(&s.world, &robots[..2], &list, Method::Auction);
        let with_big = a.shares.values().find(|v| v.contains(&0)).unwrap();
        assert_eq!(with_big, &vec![0], "{a:?}");
        let (cost, _) = bundle_cost(&s.world, &robots[0].1, &list[0]);
        assert!(a.estimate_s < (cost + 1000.0) * SECONDS_PER_UNIT, "{a:?}");
    }

    #[test]
    fn the_auction_spreads_the_work_and_beats_round_robin_or_ties() {
        let (s, robots) = three_robots();
        let rows: Vec<String> = s.world.rows.iter().map(|r| r.id.clone()).collect();
        let bundles: Vec<Bundle> = rows
            .iter()
            .map(|r| Bundle {
                goal: vec![],
                moves: vec![("x".into(), r.clone(), r.clone())],
            })
            .collect();
        let a = split(&s.world, &robots, &bundles, Method::Auction);
        let rr = split(&s.world, &robots, &bundles, Method::RoundRobin);
        assert!(a.shares.values().filter(|v| !v.is_empty()).count() >= 2);
        assert!(a.estimate_s <= rr.estimate_s + 1e-9, "{a:?} vs {rr:?}");
        let one = split(&s.world, &robots[..1], &bundles, Method::Auction);
        assert!(a.estimate_s < one.estimate_s);
    }
}
