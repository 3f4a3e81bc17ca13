//! Base navigation on a store map: inflation, A*, smoothing, following, base placement.

#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once

use shelfbot::skills::motion::nav::*;

/// A 4.0 x 3.6 m store at 0.1 m cells: walls, two rows of two shelf blocks, start S and goal G.
fn store() -> String {
    let (w, h) = (40, 36);
    let mut rows = Vec::new();
    for y in 0..h {
        let mut r = String::new();
        for x in 0..w {
            let wall = x == 0 || y == 0 || x == w - 1 || y == h - 1;
            let shelf_y = (11..=13).contains(&y) || (23..=25).contains(&y);
            let shelf_x = (10..=17).contains(&x) || (22..=29).contains(&x);
            r.push(match (x, y) {
                (5, 5) => 'S',
                (34, 30) => 'G',
                _ if wall || (shelf_x && shelf_y) => '#',
                _ => '.',
            });
        }
        rows.push(r);
    }
    rows.join("\n")
}

#[test]
fn store_path_is_collision_free_and_followed() {
    let (grid, pts) = OccupancyGrid::from_chars(&store(), 0.1).unwrap();
    assert_eq!((grid.width, grid.height), (40, 36));
    let inflated = grid.inflate(0.3);
    let path = plan_path(&inflated, pts["S"], pts["G"]).unwrap();
    assert!(path
        .iter()
        .all(|c| !inflated.occupied(c.0 as i64, c.1 as i64)));
    // 8-connected steps only.
    for w in path.windows(2) {
        let dx = (w[0].0 as i64 - w[1].0 as i64).abs();
        let dy = (w[0].1 as i64 - w[1].1 as i64).abs();
        assert!(dx <= 1 && dy <= 1 && dx + dy > 0);
    }
    let smooth = smooth_path(&inflated, &path);
    assert!(smooth.len() < path.len());
    for w in smooth.windows(2) {
        assert!(inflated.segment_free(w[0], w[1]));
    }
    let len = |p: &[(f64, f64)]| {
        p.windows(2)
            .map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt())
            .sum::<f64>()
    };
    let raw: Vec<_> = path.iter().map(|c| grid.cell_center(*c)).collect();
    assert!(len(&smooth) <= len(&raw) + 1e-9);
    let (sx, sy) = grid.cell_center(pts["S"]);
    let limits = BaseLimits::default();
    let traj = follow_path(
        &smooth,
        BasePose {
            x: sx,
            y: sy,
            theta: 0.0,
        },
        &limits,
    )
    .unwrap();
    let last = traj.last().unwrap().1;
    let goal = *smooth.last().unwrap();
    assert!(
        ((last.x - goal.0).powi(2) + (last.y - goal.1).powi(2)).sqrt() <= limits.goal_tolerance
    );
    // The base centre never enters an obstacle of the raw map, and speeds respect the limits.
    for w in traj.windows(2) {
        let (a, b) = (w[0].1, w[1].1);
        assert!(
            grid.free_at(b.x, b.y),
            "base at ({:.2}, {:.2}) is in an obstacle",
            b.x,
            b.y
        );
        let v = ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt() / limits.dt;
        assert!(v <= limits.max_speed + 1e-9);
        let w_rate = shelfbot::math::wrap_angle(b.theta - a.theta).abs() / limits.dt;
        assert!(w_rate <= limits.max_turn_rate + 1e-9);
    }
}

#[test]
fn base_placement_reaches_a_row() {
    let (grid, _) = OccupancyGrid::from_chars(&store(), 0.1).unwrap();
    let inflated = grid.inflate(0.3);
    // The lower-left shelf block (cells x = 10..17, y = 11..13): its front face towards the
    // first aisle is the line y = 1.1 m, looking towards -y.
    for z in [0.3, 0.8, 1.2] {
        let row = RowTarget {
            x: 1.4,
            y: 1.1,
            z,
            face_normal: -std::f64::consts::FRAC_PI_2,
            depth: 0.05,
        };
        let p = base_placement(&inflated, &row, &ArmMount::default()).unwrap();
        assert!(inflated.free_at(p.base.x, p.base.y));
        // Facing the shelf (+y).
        assert!((p.base.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(p.base.y < 1.1);
    }
    // A row far above the arm's reach.
    let row = RowTarget {
        x: 1.4,
        y: 1.1,
        z: 2.5,
        face_normal: -std::f64::consts::FRAC_PI_2,
        depth: 0.05,
    };
    let e = base_placement(&inflated, &row, &ArmMount::default()).unwrap_err();
    assert!(e.to_string().contains("no base placement"), "{e}");
}
