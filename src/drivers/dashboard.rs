//! The dashboard server's line protocol (TCP 29999): one command per line, one reply line
//! per command, each ending in `\n`. [`Dashboard`] is the client; [`parse`] and the reply
//! constants are shared with the `mock-ur` server so both sides use one set of strings.
//!
//! May depend on: the drivers' `net`, errors and state types.

use super::net::{connect, timed};
use super::{Error, RobotMode, SafetyMode};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};

/// The greeting a controller sends on connect.
pub const GREETING: &str = "Connected: Universal Robots Dashboard Server";
/// Reply to `unlock protective stop` when it works.
pub const UNLOCK_OK: &str = "Protective stop releasing";
/// Reply to `unlock protective stop` within 5 s of the stop.
pub const UNLOCK_TOO_EARLY: &str =
    "Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective stop before unlocking";
/// PolyScope version the mock reports.
pub const POLYSCOPE_VERSION: &str = "URSoftware 5.11.1.108318 (Nov 28 2021)";

/// A dashboard command the mock understands.
#[derive(Debug, Clone, PartialEq)]
pub enum DashboardCommand {
    /// `power on`.
    PowerOn,
    /// `power off`.
    PowerOff,
    /// `brake release`.
    BrakeRelease,
    /// `play`.
    Play,
    /// `stop`.
    Stop,
    /// `pause`.
    Pause,
    /// `robotmode`.
    RobotMode,
    /// `safetymode`.
    SafetyMode,
    /// `safetystatus`.
    SafetyStatus,
    /// `programState`.
    ProgramState,
    /// `running`.
    Running,
    /// `is in remote control`.
    IsInRemoteControl,
    /// `PolyscopeVersion`.
    PolyscopeVersion,
    /// `get serial number`.
    GetSerialNumber,
    /// `get robot model`.
    GetRobotModel,
    /// `unlock protective stop`.
    UnlockProtectiveStop,
    /// `close safety popup`.
    CloseSafetyPopup,
    /// `close popup`.
    ClosePopup,
    /// `restart safety`.
    RestartSafety,
    /// `quit`.
    Quit,
    /// Mock-only fault injection: `mock protective stop`, `mock drop connections`,
    /// `mock data gap MS`, `mock data delay MS` (not on a real controller).
    Mock(String),
    /// Anything else.
    Unknown(String),
}

/// Parses one command line (without the newline).
pub fn parse(line: &str) -> DashboardCommand {
    let l = line.trim();
    let lower = l.to_ascii_lowercase();
    use DashboardCommand as C;
    match lower.as_str() {
        "power on" => C::PowerOn,
        "power off" => C::PowerOff,
        "brake release" => C::BrakeRelease,
        "play" => C::Play,
        "stop" => C::Stop,
        "pause" => C::Pause,
        "robotmode" => C::RobotMode,
        "safetymode" => C::SafetyMode,
        "safetystatus" => C::SafetyStatus,
        "programstate" => C::ProgramState,
        "running" => C::Running,
        "is in remote control" => C::IsInRemoteControl,
        "polyscopeversion" => C::PolyscopeVersion,
        "get serial number" => C::GetSerialNumber,
        "get robot model" => C::GetRobotModel,
        "unlock protective stop" => C::UnlockProtectiveStop,
        "close safety popup" => C::CloseSafetyPopup,
        "close popup" => C::ClosePopup,
        "restart safety" => C::RestartSafety,
        "quit" => C::Quit,
        _ if lower.starts_with("mock ") => C::Mock(lower[5..].to_string()),
        _ => C::Unknown(l.to_string()),
    }
}

/// A dashboard client with a timeout on every call.
#[derive(Debug)]
pub struct Dashboard {
    reader: BufReader<tokio::net::tcp::OwnedReadHalf>,
    writer: tokio::net::tcp::OwnedWriteHalf,
    timeout: Duration,
}

impl Dashboard {
    /// Connects to `addr` (`host:29999`) and reads the greeting.
    pub async fn connect(addr: &str, timeout: Duration) -> Result<Self, Error> {
        let stream = connect("dashboard", addr, timeout).await?;
        let (r, w) = stream.into_split();
        let mut d = Self {
            reader: BufReader::new(r),
            writer: w,
            timeout,
        };
        let greeting = d.read_line().await?;
        if !greeting.starts_with("Connected: Universal Robots Dashboard Server") {
            return Err(Error::Rejected {
                command: "dashboard connect".into(),
                reply: greeting,
            });
        }
        Ok(d)
    }

    async fn read_line(&mut self) -> Result<String, Error> {
        let timeout = self.timeout;
        timed("dashboard reply", timeout, async {
            let mut line = String::new();
            if self.reader.read_line(&mut line).await? == 0 {
                return Err(Error::Disconnected {
                    reason: "dashboard closed the connection".into(),
                });
            }
            Ok(line.trim_end_matches(['\r', '\n']).to_string())
        })
        .await
    }

    /// Sends one command line and returns the reply line.
    pub async fn command(&mut self, cmd: &str) -> Result<String, Error> {
        let timeout = self.timeout;
        timed("dashboard send", timeout, async {
            self.writer.write_all(format!("{cmd}\n").as_bytes()).await?;
            Ok(())
        })
        .await?;
        let reply = self.read_line().await?;
        tracing::debug!(cmd, reply = %reply, "dashboard");
        Ok(reply)
    }

    async fn expect(&mut self, cmd: &str, ok: impl Fn(&str) -> bool) -> Result<String, Error> {
        let reply = self.command(cmd).await?;
        if ok(&reply) {
            Ok(reply)
        } else {
            Err(Error::Rejected {
                command: cmd.to_string(),
                reply,
            })
        }
    }

    /// `power on`.
    pub async fn power_on(&mut self) -> Result<(), Error> {
        self.expect("power on", |r| r == "Powering on")
            .await
            .map(drop)
    }

    /// `brake release`.
    pub async fn brake_release(&mut self) -> Result<(), Error> {
        self.expect("brake release", |r| r == "Brake releasing")
            .await
            .map(drop)
    }

    /// `play`.
    pub async fn play(&mut self) -> Result<(), Error> {
        self.expect("play", |r| r == "Starting program")
            .await
            .map(drop)
    }

    /// `stop`.
    pub async fn stop(&mut self) -> Result<(), Error> {
        self.expect("stop", |r| r == "Stopped").await.map(drop)
    }

    /// `unlock protective stop`; fails with [`Error::Rejected`] within 5 s of the stop.
    pub async fn unlock_protective_stop(&mut self) -> Result<(), Error> {
        self.expect("unlock protective stop", |r| r == UNLOCK_OK)
            .await
            .map(drop)
    }

    /// `close safety popup`.
    pub async fn close_safety_popup(&mut self) -> Result<(), Error> {
        self.expect("close safety popup", |r| r == "closing safety popup")
            .await
            .map(drop)
    }

    /// `robotmode`.
    pub async fn robot_mode(&mut self) -> Result<RobotMode, Error> {
        let r = self
            .expect("robotmode", |r| r.starts_with("Robotmode: "))
            .await?;
        let name = &r["Robotmode: ".len()..];
        Ok((-1..=8)
            .map(RobotMode::from_i32)
            .find(|m| m.dashboard_name() == name)
            .unwrap_or(RobotMode::Unknown(-2)))
    }

    /// `safetymode`.
    pub async fn safety_mode(&mut self) -> Result<SafetyMode, Error> {
        let r = self
            .expect("safetymode", |r| r.starts_with("Safetymode: "))
            .await?;
        let name = &r["Safetymode: ".len()..];
        Ok((1..=9)
            .map(SafetyMode::from_i32)
            .find(|m| m.dashboard_name() == name)
            .unwrap_or(SafetyMode::Unknown(-1)))
    }

    /// `is in remote control`.
    pub async fn is_in_remote_control(&mut self) -> Result<bool, Error> {
        Ok(self.command("is in remote control").await?.contains("true"))
    }

    /// `PolyscopeVersion`.
    pub async fn polyscope_version(&mut self) -> Result<String, Error> {
        self.command("PolyscopeVersion").await
    }

    /// `get serial number`.
    pub async fn serial_number(&mut self) -> Result<String, Error> {
        self.expect("get serial number", |r| {
            !r.is_empty() && r.bytes().all(|b| b.is_ascii_digit())
        })
        .await
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_commands() {
        assert_eq!(parse("power on"), DashboardCommand::PowerOn);
        assert_eq!(
            parse("PolyscopeVersion\r"),
            DashboardCommand::PolyscopeVersion
        );
        assert_eq!(
            parse("unlock protective stop"),
            DashboardCommand::UnlockProtectiveStop
        );
        assert_eq!(
            parse("mock protective stop"),
            DashboardCommand::Mock("protective stop".into())
        );
        assert_eq!(parse("dance"), DashboardCommand::Unknown("dance".into()));
    }
}
