//! Real-time scheduling for the 500 Hz loops (the `mock-ur` cycle thread, a client's receive
//! thread), as ur_rtde does with its `rt_priority` option: `SCHED_FIFO` at a given priority for
//! the calling thread. Needs `CAP_SYS_NICE` (root, or `ulimit -r`); without it the call fails
//! and the thread keeps the normal scheduler, which is what callers fall back to.
//!
//! ```
//! use shelfbot::drivers::rt::set_realtime_priority;
//! // Priority 0 is not a SCHED_FIFO priority: refused before the kernel is asked.
//! assert!(set_realtime_priority(0).is_err());
//! ```
//!
//! May depend on: the drivers' errors.

use super::Error;

/// Puts the calling thread on `SCHED_FIFO` at `priority` (1-99). Linux only; elsewhere, and
/// when the process lacks the privilege, an error says why and nothing changes.
pub fn set_realtime_priority(priority: i32) -> Result<(), Error> {
    if !(1..=99).contains(&priority) {
        return Err(Error::InvalidArgument {
            name: "real-time priority (1-99)",
            value: f64::from(priority),
        });
    }
    imp::set_fifo(priority)
}

#[cfg(target_os = "linux")]
mod imp {
    use super::Error;

    #[repr(C)]
    struct SchedParam {
        sched_priority: i32,
    }

    const SCHED_FIFO: i32 = 1;

    unsafe extern "C" {
        fn sched_setscheduler(pid: i32, policy: i32, param: *const SchedParam) -> i32;
    }

    pub(super) fn set_fifo(priority: i32) -> Result<(), Error> {
        let p = SchedParam {
            sched_priority: priority,
        };
        // SAFETY: glibc's sched_setscheduler reads one `struct sched_param` (a single int) from
        // a valid pointer; pid 0 is the calling thread.
        let rc = unsafe { sched_setscheduler(0, SCHED_FIFO, &p) };
        if rc == 0 {
            Ok(())
        } else {
            Err(Error::Io(std::io::Error::last_os_error()))
        }
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    use super::Error;

    pub(super) fn set_fifo(_priority: i32) -> Result<(), Error> {
        Err(Error::NotReady {
            reason: "real-time priority is only implemented on Linux".into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_priorities_are_refused() {
        for p in [0, -1, 100] {
            assert!(matches!(
                set_realtime_priority(p),
                Err(Error::InvalidArgument { .. })
            ));
        }
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_thread_gets_fifo_or_a_permission_error() {
        // On a thread of its own so the test runner's threads keep their scheduler.
        let r = std::thread::spawn(|| set_realtime_priority(5))
            .join()
            .unwrap();
        match r {
            Ok(()) => {}
            Err(Error::Io(e)) => assert_eq!(e.kind(), std::io::ErrorKind::PermissionDenied),
            Err(e) => panic!("unexpected error {e}"),
        }
    }
}
