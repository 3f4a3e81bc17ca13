//! Operator signals for the long-running commands (`shelfbot run`, `shelfbot mock-ur`):
//! SIGINT (Ctrl-C) and SIGTERM, through `tokio::signal` (no hand-written handlers).
//!
//! `shelfbot run` ([`watch`]): the first signal raises the run's interrupt, so the executor halts
//! the running skill, stops the arm and the base, waits until the robot stands still and the
//! run writes its report (exit 130 for SIGINT, 143 for SIGTERM); a second signal sends a stop
//! command and exits at once with the same code. `shelfbot mock-ur` ([`first`]) shuts down on
//! the first.
//!
//! May depend on: nothing in the crate.

/// A signal that stops a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGINT (Ctrl-C).
    Int,
    /// SIGTERM.
    Term,
}

impl Signal {
    /// `SIGINT` or `SIGTERM`.
    ///
    /// ```
    /// use shelfbot::signals::Signal;
    /// assert_eq!(Signal::Int.name(), "SIGINT");
    /// assert_eq!(Signal::from_name("SIGTERM"), Some(Signal::Term));
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Signal::Int => "SIGINT",
            Signal::Term => "SIGTERM",
        }
    }

    /// The signal of a name from [`Signal::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "SIGINT" => Some(Signal::Int),
            "SIGTERM" => Some(Signal::Term),
            _ => None,
        }
    }

    /// The exit code of a command it stopped: 128 + the signal number (130, 143).
    ///
    /// ```
    /// use shelfbot::signals::Signal;
    /// assert_eq!(Signal::Int.exit_code(), 130);
    /// assert_eq!(Signal::Term.exit_code(), 143);
    /// ```
    pub fn exit_code(self) -> u8 {
        match self {
            Signal::Int => 130,
            Signal::Term => 143,
        }
    }
}

/// The next of two installed signal streams.
async fn next(
    int: &mut tokio::signal::unix::Signal,
    term: &mut tokio::signal::unix::Signal,
) -> Signal {
    tokio::select! {
        _ = int.recv() => Signal::Int,
        _ = term.recv() => Signal::Term,
    }
}

/// Waits for the first SIGINT or SIGTERM (inside a tokio runtime).
pub async fn first() -> std::io::Result<Signal> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut int = signal(SignalKind::interrupt())?;
    let mut term = signal(SignalKind::terminate())?;
    Ok(next(&mut int, &mut term).await)
}

/// Handles SIGINT and SIGTERM on a background thread from now on: the first calls `first`
/// with the signal (`shelfbot run` raises its interrupt there); a second one runs `stop` (a
/// stop command to the robot, bounded by the caller) and exits the process at once with the
/// signal's exit code. Returns when the handlers are installed.
pub fn watch(
    first: impl FnOnce(Signal) + Send + 'static,
    stop: impl FnOnce() + Send + 'static,
) -> std::io::Result<()> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<std::io::Result<()>>();
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            rt.block_on(async move {
                use tokio::signal::unix::{signal, SignalKind};
                let (mut int, mut term) = match (
                    signal(SignalKind::interrupt()),
                    signal(SignalKind::terminate()),
                ) {
                    (Ok(i), Ok(t)) => (i, t),
                    (Err(e), _) | (_, Err(e)) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(()));
                let s = next(&mut int, &mut term).await;
                eprintln!(
                    "{}: stopping the robot and writing the report (again to exit at once)",
                    s.name()
                );
                tracing::warn!(signal = s.name(), "interrupted");
                first(s);
                let s = next(&mut int, &mut term).await;
                eprintln!("{} again: a stop command to the robot, then exit", s.name());
                // the stop command may run its own runtime: not on this one's thread
                let _ = std::thread::spawn(stop).join();
                std::process::exit(i32::from(s.exit_code()));
            });
        })?;
    ready_rx
        .recv()
        .map_err(|_| std::io::Error::other("the signal thread ended before it was ready"))?
}
