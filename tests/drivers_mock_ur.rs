//! Black-box tests of `mock-ur` over TCP (port 0, loopback): raw RTDE bytes, the native
//! client (connect, subscribe, move, reconnect after a restart, watchdog, protective stop and
//! recovery), the `Robot` contract on both backends, and timeouts on a paused clock.
#![allow(clippy::needless_range_loop)]

use shelfbot::drivers::limits::Limited;
use shelfbot::drivers::mock::MockRobot;
use shelfbot::drivers::mock_ur::{MockUr, MockUrConfig, RunningMockUr, ServerFault};
use shelfbot::drivers::native::{RtdeConfig, RtdeControl, RtdeReceive, RtdeRobot};
use shelfbot::drivers::rtde::client::RtdeConnection;
use shelfbot::drivers::rtde::connection::PackageReader;
use shelfbot::drivers::rtde::package::Reply;
use shelfbot::drivers::{wait_until_settled, Error, Joints, Robot, SafetyMode};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

fn test_config() -> MockUrConfig {
    MockUrConfig {
        unlock_delay: 0.3,
        ..MockUrConfig::ephemeral()
    }
}

fn client_config(m: &RunningMockUr) -> RtdeConfig {
    RtdeConfig {
        rtde_port: m.addrs.rtde.port(),
        dashboard_port: m.addrs.dashboard.port(),
        script_port: m.addrs.script[1].port(),
        ..RtdeConfig::new("127.0.0.1")
    }
}

async fn read_exact(s: &mut TcpStream, n: usize) -> Vec<u8> {
    let mut b = vec![0u8; n];
    tokio::time::timeout(Duration::from_secs(2), s.read_exact(&mut b))
        .await
        .unwrap()
        .unwrap();
    b
}

fn names_payload(freq: Option<f64>, names: &str) -> Vec<u8> {
    let mut p = freq.map(|f| f.to_be_bytes().to_vec()).unwrap_or_default();
    p.extend_from_slice(names.as_bytes());
    p
}

fn frame(kind: u8, payload: &[u8]) -> Vec<u8> {
    let mut b = ((payload.len() + 3) as u16).to_be_bytes().to_vec();
    b.push(kind);
    b.extend_from_slice(payload);
    b
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn raw_rtde_exchange_matches_the_protocol() {
    let m = MockUr::spawn(&test_config()).await.unwrap();
    let mut s = TcpStream::connect(m.addrs.rtde).await.unwrap();
    s.write_all(&[0, 5, b'V', 0, 2]).await.unwrap();
    assert_eq!(read_exact(&mut s, 4).await, [0, 4, b'V', 1]);
    s.write_all(&[0, 3, b'v']).await.unwrap();
    let v = read_exact(&mut s, 19).await;
    assert_eq!(&v[..3], &[0, 19, b'v']);
    assert_eq!(u32::from_be_bytes([v[3], v[4], v[5], v[6]]), 5);
    // Outputs, with ur_rtde's trailing comma; recipe ids in setup order.
    s.write_all(&frame(
        b'O',
        &names_payload(Some(500.0), "timestamp,actual_q,"),
    ))
    .await
    .unwrap();
    let want = b"\x01DOUBLE,VECTOR6D";
    assert_eq!(read_exact(&mut s, 3 + want.len()).await, frame(b'O', want));
    s.write_all(&frame(b'O', &names_payload(Some(250.0), "runtime_state,")))
        .await
        .unwrap();
    assert_eq!(read_exact(&mut s, 3 + 7).await, frame(b'O', b"\x02UINT32"));
    s.write_all(&frame(b'O', &names_payload(Some(500.0), "bogus_variable")))
        .await
        .unwrap();
    assert_eq!(
        read_exact(&mut s, 3 + 10).await,
        frame(b'O', b"\x00NOT_FOUND")
    );
    // Inputs: the same register in two recipes of one client is fine.
    s.write_all(&frame(
        b'I',
        b"input_int_register_0,input_double_register_0,",
    ))
    .await
    .unwrap();
    assert_eq!(
        read_exact(&mut s, 3 + 13).await,
        frame(b'I', b"\x01INT32,DOUBLE")
    );
    s.write_all(&frame(b'I', b"input_int_register_0,"))
        .await
        .unwrap();
    assert_eq!(read_exact(&mut s, 3 + 6).await, frame(b'I', b"\x02INT32"));
    // ... but another client gets IN_USE.
    let mut other = RtdeConnection::connect(&m.addrs.rtde.to_string(), Duration::from_secs(2))
        .await
        .unwrap();
    let err = other
        .setup_inputs(&["input_int_register_0"])
        .await
        .unwrap_err();
    assert!(
        matches!(&err, Error::Rejected { reply, .. } if reply.contains("IN_USE")),
        "{err}"
    );
    // Nothing unsolicited before the start reply.
    let mut probe = [0u8; 1];
    assert!(
        tokio::time::timeout(Duration::from_millis(100), s.read(&mut probe))
            .await
            .is_err()
    );
    s.write_all(&[0, 3, b'S']).await.unwrap();
    assert_eq!(read_exact(&mut s, 4).await, [0, 4, b'S', 1]);
    // Then data: recipe 1 every cycle (1 + 8 + 48 bytes), recipe 2 every other.
    let mut r = PackageReader::new(s);
    let (mut ones, mut twos, mut last_t) = (0, 0, 0.0);
    while ones < 50 {
        match r.read_reply().await.unwrap() {
            Some(Reply::Data(d)) if d.recipe_id == 1 => {
                assert_eq!(d.payload.len(), 56);
                let t = f64::from_be_bytes(d.payload[..8].try_into().unwrap());
                assert!(t > last_t);
                last_t = t;
                ones += 1;
            }
            Some(Reply::Data(d)) if d.recipe_id == 2 => {
                assert_eq!(d.payload.len(), 4);
                twos += 1;
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    assert!((20..=30).contains(&twos), "recipe 2 at half rate: {twos}");
    m.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn native_client_moves_and_reconnects_after_a_restart() {
    let m = MockUr::spawn(&test_config()).await.unwrap();
    let cfg = client_config(&m);
    let ports = (
        m.addrs.rtde.port(),
        m.addrs.dashboard.port(),
        m.addrs.script.iter().map(|a| a.port()).collect::<Vec<_>>(),
    );
    let control = RtdeControl::connect(&cfg).await.unwrap();
    assert!(control.program_running());
    let recv = RtdeReceive::connect_default(&cfg).await.unwrap();
    let q: Joints = [0.4, -1.3, 1.2, -1.4, -1.6, 0.3];
    control.move_j(&q, 1.5, 3.0).await.unwrap();
    assert!(control.moving());
    control.wait_settled(Duration::from_secs(5)).await.unwrap();
    recv.wait_update(Duration::from_secs(1)).await.unwrap();
    let got = recv.actual_q().unwrap();
    for i in 0..6 {
        assert!((got[i] - q[i]).abs() < 1e-9, "{got:?}");
    }
    let mut pose = recv.actual_tcp_pose().unwrap();
    pose[2] += 0.05;
    control.move_l(&pose, 0.5, 2.0).await.unwrap();
    control.wait_settled(Duration::from_secs(5)).await.unwrap();
    recv.wait_update(Duration::from_secs(1)).await.unwrap();
    let p = recv.actual_tcp_pose().unwrap();
    for i in 0..6 {
        assert!((p[i] - pose[i]).abs() < 1e-6, "{p:?} vs {pose:?}");
    }
    // The control interface does not check joint limits (the `Limited` decorator does):
    // the controller refuses the target with error code 1 (out of limits), and the arm stays.
    let before = recv.actual_q().unwrap();
    let err = control
        .move_j(&[0.0, 0.0, 3.5, 0.0, 0.0, 0.0], 1.0, 1.0)
        .await
        .unwrap_err();
    assert!(
        matches!(&err, Error::Rejected { reply, .. } if reply == "error code 1"),
        "{err}"
    );
    recv.wait_update(Duration::from_secs(1)).await.unwrap();
    assert_eq!(recv.actual_q().unwrap(), before);

    // Kill the mock: both interfaces notice.
    m.shutdown().await;
    tokio::time::timeout(Duration::from_secs(3), async {
        while recv.is_connected() || control.is_connected() {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await
    .unwrap();
    assert!(matches!(
        control.move_j(&q, 1.0, 1.0).await,
        Err(Error::Disconnected { .. })
    ));
    // Restart on the same ports: they reconnect and set their recipes up again.
    let cfg2 = MockUrConfig {
        rtde_port: ports.0,
        dashboard_port: ports.1,
        script_ports: ports.2,
        ..test_config()
    };
    let m2 = MockUr::spawn(&cfg2).await.unwrap();
    tokio::time::timeout(Duration::from_secs(5), async {
        while !(recv.is_connected() && control.is_connected()) {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await
    .unwrap();
    assert_eq!(recv.reconnects(), 1);
    recv.wait_update(Duration::from_secs(1)).await.unwrap();
    // The new controller runs no program: the next command re-uploads it.
    control.move_j(&q, 1.5, 3.0).await.unwrap();
    control.wait_settled(Duration::from_secs(5)).await.unwrap();
    assert!(control.program_running());
    recv.wait_update(Duration::from_secs(1)).await.unwrap();
    assert_eq!(recv.actual_q().unwrap(), q);
    m2.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn watchdog_stops_the_program_without_heartbeat_and_data_gap_times_out() {
    let m = MockUr::spawn(&test_config()).await.unwrap();
    let cfg = client_config(&m);
    let recv = RtdeReceive::connect(&cfg, &["timestamp", "runtime_state"])
        .await
        .unwrap();
    let control = RtdeControl::connect(&cfg).await.unwrap();
    tokio::time::sleep(Duration::from_millis(400)).await;
    assert_eq!(
        recv.latest().int("runtime_state"),
        Some(2),
        "heartbeat keeps it playing"
    );
    drop(control);
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert_eq!(
        recv.latest().int("runtime_state"),
        Some(1),
        "watchdog stopped the program"
    );

    m.shared
        .inject(ServerFault::DataGap(Duration::from_millis(400)));
    // Packages already written before the fault (in the socket, or not yet read by the
    // client's task on a busy machine) may still arrive: let them drain, then expect silence
    // for 150 ms inside the 400 ms gap.
    tokio::time::sleep(Duration::from_millis(50)).await;
    let err = recv
        .wait_update(Duration::from_millis(150))
        .await
        .unwrap_err();
    assert!(matches!(err, Error::Timeout { .. }), "{err}");
    recv.wait_update(Duration::from_secs(1)).await.unwrap();

    m.shared.inject(ServerFault::DropConnections);
    tokio::time::timeout(Duration::from_secs(3), async {
        while recv.reconnects() == 0 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await
    .unwrap();
    recv.wait_update(Duration::from_secs(1)).await.unwrap();
    m.shutdown().await;
}

/// A skill written once against `dyn Robot`: move, check, stop.
fn exercise(robot: &mut dyn Robot, poll: Duration) {
    let st = robot.state().unwrap();
    let mut q = st.q;
    q[0] += 0.3;
    q[5] -= 0.2;
    robot.move_j(&q, 1.0, 2.0).unwrap();
    let st = wait_until_settled(robot, Duration::from_secs(10), poll).unwrap();
    for i in 0..6 {
        assert!(
            (st.q[i] - q[i]).abs() < 1e-6,
            "{}: {:?}",
            robot.name(),
            st.q
        );
    }
    let mut pose = st.tcp_pose;
    pose[2] -= 0.04;
    robot.move_l(&pose, 0.25, 1.2).unwrap();
    let st = wait_until_settled(robot, Duration::from_secs(10), poll).unwrap();
    for i in 0..6 {
        assert!(
            (st.tcp_pose[i] - pose[i]).abs() < 1e-6,
            "{}: {:?}",
            robot.name(),
            st.tcp_pose
        );
    }
    let err = robot
        .move_j(&[0.0, 0.0, 4.0, 0.0, 0.0, 0.0], 1.0, 1.0)
        .unwrap_err();
    assert!(matches!(err, Error::OutOfLimit { joint: 2, .. }), "{err}");
}

#[test]
fn robot_contract_holds_for_mock_and_rtde_with_protective_stop_recovery() {
    exercise(&mut MockRobot::new(), Duration::from_millis(10));

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let m = rt.block_on(MockUr::spawn(&test_config())).unwrap();
    let mut robot = Limited::new(RtdeRobot::connect(client_config(&m)).unwrap());
    exercise(&mut robot, Duration::from_millis(5));

    // Protective stop: commands fail until recover() (dashboard unlock + re-upload).
    let mut q = robot.state().unwrap().q;
    q[0] -= 0.5;
    robot.move_j(&q, 0.5, 1.0).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    m.shared.inject(ServerFault::ProtectiveStop);
    std::thread::sleep(Duration::from_millis(50));
    let st = robot.state().unwrap();
    assert_eq!(st.safety_mode, SafetyMode::ProtectiveStop);
    assert!(!st.moving);
    assert!(matches!(
        robot.move_j(&q, 0.5, 1.0),
        Err(Error::ProtectiveStop)
    ));
    robot.recover().unwrap();
    assert_eq!(robot.state().unwrap().safety_mode, SafetyMode::Normal);
    robot.move_j(&q, 1.0, 2.0).unwrap();
    let st = wait_until_settled(
        &mut robot,
        Duration::from_secs(10),
        Duration::from_millis(5),
    )
    .unwrap();
    assert!((st.q[0] - q[0]).abs() < 1e-9);
    drop(robot);
    rt.block_on(m.shutdown());
}

#[tokio::test(start_paused = true)]
async fn calls_time_out_on_a_silent_controller() {
    // A server that accepts and never answers.
    let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = l.local_addr().unwrap().to_string();
    tokio::spawn(async move {
        let mut held = Vec::new();
        while let Ok((s, _)) = l.accept().await {
            held.push(s);
        }
    });
    let t0 = tokio::time::Instant::now();
    let err = RtdeConnection::connect(&addr, Duration::from_secs(2))
        .await
        .unwrap_err();
    assert!(matches!(err, Error::Timeout { .. }), "{err}");
    assert!(t0.elapsed() >= Duration::from_secs(2));
    let err = shelfbot::drivers::dashboard::Dashboard::connect(&addr, Duration::from_secs(3))
        .await
        .unwrap_err();
    assert!(matches!(err, Error::Timeout { .. }), "{err}");
}
