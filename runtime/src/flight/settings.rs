//! How the control thread runs, beyond the diagram and the safety settings: [`FlightOptions`] (log ring, log
//! formats, live view, summary keys, real-time scheduling), [`LogFull`], and applying and undoing SCHED_FIFO and
//! mlockall for the flight (`--rt-priority`, `--mlockall`).

// mlockall and SCHED_FIFO are libc calls.
#![allow(unsafe_code)]

use crate::record::{DiagramSource, Formats};
use serde_json::{json, Value};

/// How the control thread runs, beyond the diagram and the safety settings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FlightOptions {
    /// Put the control thread on SCHED_FIFO at this priority (1–99) for the flight (`--rt-priority`).
    pub rt_priority: Option<i32>,
    /// Lock all of the process's memory, now and future (`--mlockall`), so that no tick waits on a page fault.
    pub mlockall: bool,
    /// Rows the log ring holds before a tick's row is dropped (tests make it tiny to force drops).
    pub log_queue_rows: usize,
    /// What a tick does when the log ring is full; `None`: drop on the wall clock, wait on a virtual clock.
    pub log_full: Option<LogFull>,
    /// Which logs the writer thread writes: `log.csv`, `log.mcap` (`--record`).
    pub formats: Formats,
    /// The diagram's files and hash, attached to `log.mcap` (the flight runners set it after loading).
    pub source: Option<DiagramSource>,
    /// Keys the caller adds to `summary.json` (and to `log.mcap`'s `summary` metadata): scenario, seed, ….
    pub summary_extra: Vec<(String, Value)>,
    /// Serve the live view on this address (`--live`, [`crate::record::live`]).
    pub live: Option<String>,
}

/// What a tick does with its log row when the ring is full (the writer thread has fallen behind).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFull {
    /// Drop the row and count it (`log_rows_dropped`): a real-time tick never waits for the disk.
    Drop,
    /// Wait for the writer: a virtual-clock flight has no deadline to miss, and its log is to be complete.
    Wait,
}

/// No real-time scheduling, no memory locking, `log.csv` only, a ring of [`LOG_QUEUE_ROWS`].
impl Default for FlightOptions {
    fn default() -> Self {
        FlightOptions {
            rt_priority: None,
            mlockall: false,
            log_queue_rows: LOG_QUEUE_ROWS,
            log_full: None,
            formats: Formats::CSV,
            source: None,
            summary_extra: Vec::new(),
            live: None,
        }
    }
}

/// The log ring's default size: 40 s of rows at 100 Hz, far more than a disk stall lasts, a few MB at most.
pub const LOG_QUEUE_ROWS: usize = 4096;

/// What the real-time settings came to, for the summary; undone by [`RealTime::restore`].
#[derive(Default)]
pub(super) struct RealTime {
    /// The control thread's scheduling before SCHED_FIFO (policy, priority), to restore after the flight.
    previous: Option<(i32, i32)>,
    locked: bool,
    warnings: Vec<String>,
}

impl RealTime {
    /// Applies `o` to the calling (control) thread. Not permitted is a warning, not an error: the flight goes on
    /// with the normal scheduler (a real-time priority narrows the tail of the tick timing, it is not what keeps the
    /// vehicle safe; the watchdogs are), and the summary says what was applied.
    pub(super) fn apply(o: &FlightOptions) -> RealTime {
        let mut rt = RealTime::default();
        if o.mlockall {
            match lock_memory() {
                Ok(()) => rt.locked = true,
                Err(e) => rt.warnings.push(format!(
                    "warning: --mlockall: {e}; it needs CAP_IPC_LOCK (root) or a locked-memory limit as large as \
                     the process (`ulimit -l unlimited`, or `memlock` in /etc/security/limits.conf); flying \
                     with unlocked memory"
                )),
            }
        }
        if let Some(p) = o.rt_priority {
            match set_fifo(p) {
                Ok(prev) => rt.previous = Some(prev),
                Err(e) => rt.warnings.push(format!(
                    "warning: --rt-priority {p}: {e}; SCHED_FIFO needs CAP_SYS_NICE (root) or a real-time \
                     priority limit of at least {p} (`ulimit -r {p}`, or `rtprio` in /etc/security/limits.conf); \
                     flying with the normal scheduler"
                )),
            }
        }
        for w in &rt.warnings {
            eprintln!("{w}");
        }
        rt
    }

    pub(super) fn summary(&self, o: &FlightOptions) -> Value {
        json!({
            "rt_priority": o.rt_priority,
            "rt_priority_applied": self.previous.is_some(),
            "mlockall": o.mlockall,
            "mlockall_applied": self.locked,
            "warnings": self.warnings,
        })
    }

    /// Puts the control thread back on its scheduler and unlocks memory: in-process callers (tests, campaigns)
    /// go on as before the flight.
    pub(super) fn restore(&self) {
        #[cfg(target_os = "linux")]
        {
            if let Some((policy, prio)) = self.previous {
                let p = libc::sched_param {
                    sched_priority: prio,
                };
                // SAFETY: `p` is a valid sched_param; 0 names the calling thread. Lowering never needs a privilege.
                unsafe { libc::sched_setscheduler(0, policy, &p) };
            }
            if self.locked {
                // SAFETY: no arguments; undoes mlockall.
                unsafe { libc::munlockall() };
            }
        }
    }
}

/// mlockall(MCL_CURRENT | MCL_FUTURE), or why not.
fn lock_memory() -> Result<(), String> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: flags only; no memory is passed.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    }
    #[cfg(not(target_os = "linux"))]
    Err("only supported on Linux".into())
}

/// Puts the calling thread on SCHED_FIFO at `prio`; returns its previous policy and priority, or why not.
fn set_fifo(prio: i32) -> Result<(i32, i32), String> {
    #[cfg(target_os = "linux")]
    {
        let mut old = libc::sched_param { sched_priority: 0 };
        // SAFETY: 0 names the calling thread; `old` and `p` are valid sched_params.
        let policy = unsafe { libc::sched_getscheduler(0) };
        // SAFETY: as above; `old` outlives the call.
        let got = unsafe { libc::sched_getparam(0, &mut old) };
        if policy < 0 || got != 0 {
            return Err(format!(
                "cannot read the thread's scheduler ({})",
                std::io::Error::last_os_error()
            ));
        }
        let p = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: 0 names the calling thread; `p` is a valid sched_param that outlives the call.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } == 0 {
            Ok((policy, old.sched_priority))
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = prio;
        Err("only supported on Linux".into())
    }
}
