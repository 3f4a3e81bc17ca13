//! The dashboard server (29999): a greeting, then one reply line per command line, with a
//! real controller's reply strings. `mock ...` commands inject faults (mock only).

use super::{ServerFault, Shared};
use crate::drivers::dashboard::{self, DashboardCommand as C};
use crate::drivers::Error;
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;
use tokio::sync::watch;

/// Serial number the mock reports.
pub const SERIAL_NUMBER: &str = "20205500001";

/// Serves one dashboard connection.
pub async fn serve(
    sock: TcpStream,
    shared: Arc<Shared>,
    mut stop: watch::Receiver<bool>,
) -> Result<(), Error> {
    let (r, mut w) = sock.into_split();
    let mut lines = BufReader::new(r).lines();
    w.write_all(format!("{}\n", dashboard::GREETING).as_bytes())
        .await?;
    loop {
        tokio::select! {
            l = lines.next_line() => {
                let Some(line) = l? else { return Ok(()) };
                let cmd = dashboard::parse(&line);
                let quit = cmd == C::Quit;
                let reply = answer(&shared, cmd);
                w.write_all(format!("{reply}\n").as_bytes()).await?;
                if quit {
                    return Ok(());
                }
            }
            _ = stop.changed() => return Ok(()),
        }
    }
}

/// The reply line (without newline) to one command.
pub fn answer(shared: &Shared, cmd: C) -> String {
    use crate::drivers::rtde::vars::runtime;
    let mut c = shared.ctl();
    match cmd {
        C::PowerOn => {
            c.power_on();
            "Powering on".into()
        }
        C::PowerOff => {
            c.power_off();
            "Powering off".into()
        }
        C::BrakeRelease => {
            c.brake_release();
            "Brake releasing".into()
        }
        C::Play => {
            if c.play() {
                "Starting program".into()
            } else {
                "Failed to execute: play".into()
            }
        }
        C::Stop => {
            c.stop_program("dashboard stop");
            "Stopped".into()
        }
        C::Pause => {
            if c.runtime_state() == runtime::PLAYING {
                "Pausing program".into()
            } else {
                "Failed to execute: pause".into()
            }
        }
        C::RobotMode => format!("Robotmode: {}", c.robot_mode().dashboard_name()),
        C::SafetyMode => format!("Safetymode: {}", c.safety_mode().dashboard_name()),
        C::SafetyStatus => format!("Safetystatus: {}", c.safety_mode().dashboard_name()),
        C::ProgramState => {
            if c.runtime_state() == runtime::PLAYING {
                "PLAYING <unnamed>".into()
            } else {
                "STOPPED <unnamed>".into()
            }
        }
        C::Running => format!("Program running: {}", c.runtime_state() == runtime::PLAYING),
        C::IsInRemoteControl => "true".into(),
        C::PolyscopeVersion => dashboard::POLYSCOPE_VERSION.into(),
        C::GetSerialNumber => SERIAL_NUMBER.into(),
        C::GetRobotModel => "UR5".into(),
        C::UnlockProtectiveStop => match c.unlock_protective_stop() {
            Ok(()) => dashboard::UNLOCK_OK.into(),
            Err(reply) => reply.into(),
        },
        C::CloseSafetyPopup => "closing safety popup".into(),
        C::ClosePopup => "closing popup".into(),
        C::RestartSafety => "Restarting safety".into(),
        C::Quit => "Disconnected".into(),
        C::Mock(what) => {
            drop(c);
            mock_command(shared, &what)
        }
        C::Unknown(s) => format!("could not understand: '{s}'"),
    }
}

fn mock_command(shared: &Shared, what: &str) -> String {
    let words: Vec<&str> = what.split_whitespace().collect();
    let ms = |w: Option<&&str>| w.and_then(|s| s.parse::<u64>().ok());
    let fault = match words.as_slice() {
        ["protective", "stop"] => Some(ServerFault::ProtectiveStop),
        ["drop", "connections"] => Some(ServerFault::DropConnections),
        ["data", "gap", rest @ ..] => {
            ms(rest.first()).map(|m| ServerFault::DataGap(Duration::from_millis(m)))
        }
        ["slow", "data", rest @ ..] => ms(rest.first()).map(ServerFault::SlowData),
        _ => None,
    };
    match fault {
        Some(f) => {
            shared.inject(f);
            format!("mock: {what}")
        }
        None => format!("could not understand: 'mock {what}'"),
    }
}
