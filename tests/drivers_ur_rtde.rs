//! The `ur-rtde` feature: ur_rtde (C++) through cxx drives `mock-ur` (moveJ / getActualQ).
//! ur_rtde hard-codes the controller ports, so the mock runs on its defaults (30004, 29999,
//! 30001-30003) on loopback.
//!
//! `scripts/build-ur-rtde.sh && UR_RTDE_PREFIX=target/ur-rtde cargo test --features ur-rtde --test drivers_ur_rtde`
#![cfg(feature = "ur-rtde")]

use shelfbot::drivers::limits::Limited;
use shelfbot::drivers::mock_ur::{MockUr, MockUrConfig};
use shelfbot::drivers::ur_rtde::UrRtdeRobot;
use shelfbot::drivers::{wait_until_settled, Error, Robot};
use shelfbot::kinematics::ur5e;
use shelfbot::math::pose_to_ur;
use std::time::Duration;

#[test]
fn ur_rtde_move_j_reaches_the_target_on_mock_ur() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let m = rt
        .block_on(MockUr::spawn(&MockUrConfig {
            unlock_delay: 0.3,
            ..MockUrConfig::default()
        }))
        .unwrap();
    let mut robot = Limited::new(UrRtdeRobot::connect("127.0.0.1").unwrap());
    let q = [0.3, -1.4, 1.3, -1.5, -1.57, 0.2];
    robot.move_j(&q, 1.05, 1.4).unwrap();
    let st = wait_until_settled(
        &mut robot,
        Duration::from_secs(10),
        Duration::from_millis(5),
    )
    .unwrap();
    for (got, want) in st.q.iter().zip(&q) {
        assert!((got - want).abs() < 1e-4, "getActualQ {:?} vs {q:?}", st.q);
    }
    // getActualTCPPose through the bridge is the UR5e's forward kinematics of that q.
    let fk = pose_to_ur(&ur5e::fk(&q));
    for (got, want) in st.tcp_pose[..3].iter().zip(&fk[..3]) {
        assert!(
            (got - want).abs() < 1e-4,
            "getActualTCPPose {:?} vs {fk:?}",
            st.tcp_pose
        );
    }
    let err = robot
        .move_j(&[0.0, 0.0, 4.0, 0.0, 0.0, 0.0], 1.0, 1.0)
        .unwrap_err();
    assert!(matches!(err, Error::OutOfLimit { joint: 2, .. }), "{err}");
    drop(robot);
    rt.block_on(m.shutdown());
}
