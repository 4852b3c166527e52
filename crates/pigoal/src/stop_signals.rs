//! SIGINT and SIGTERM, caught so that work stops at a safe point instead of dying mid-write:
//! a run between steps with a checkpoint (`pigoal train`), a sweep after forwarding the signal
//! to its runs and waiting for them (`pigoal sweep`). A second signal ends the process at once,
//! as it would without pigoal's handler.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::Result;
use signal_hook::consts::{SIGINT, SIGTERM};

pub struct StopSignals {
    /// The number of the signal caught; 0 before any.
    caught: Arc<AtomicUsize>,
}

impl StopSignals {
    pub fn catch() -> Result<Self> {
        let caught = Arc::new(AtomicUsize::new(0));
        let once = Arc::new(AtomicBool::new(false));
        for signal in [SIGINT, SIGTERM] {
            // Registered first, so it sees `once` as it was before this signal set it.
            signal_hook::flag::register_conditional_default(signal, once.clone())?;
            signal_hook::flag::register(signal, once.clone())?;
            signal_hook::flag::register_usize(signal, caught.clone(), signal as usize)?;
        }
        Ok(Self { caught })
    }

    /// The signal caught, if one was.
    pub fn caught(&self) -> Option<i32> {
        match self.caught.load(Ordering::SeqCst) {
            0 => None,
            signal => Some(signal as i32),
        }
    }

    /// The caught signal's name, as a status file says it.
    pub fn name(signal: i32) -> &'static str {
        if signal == SIGINT { "SIGINT" } else { "SIGTERM" }
    }

    /// The exit status of a process that stopped on `signal` after saving its work.
    pub fn exit_status(signal: i32) -> u8 {
        128 + signal as u8
    }
}
