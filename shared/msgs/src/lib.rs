//! The payloads every pipeline process exchanges over iceoryx2 (the model's own step types in
//! a [`Tick`] envelope, and the one gains type), the check of every payload a process reads,
//! the service names, and the one QoS helper from which the launcher creates every service.
//!
//! Every payload is `#[repr(C)]`, `ZeroCopySend`, fixed-size, with a stable versioned
//! `type_name`, and carries the control tick it belongs to and a `CLOCK_MONOTONIC` stamp taken
//! just before publishing (for latency measurement only: no wall-clock time enters the maths).

pub mod check;
pub mod layout;
pub mod payload;
pub mod probe;
pub mod services;
pub mod text;

pub use check::{Limits, PayloadIssue, Refused};
pub use payload::*;
pub use services::{Channel, ChannelKind};
pub use text::FixedText;

/// `CLOCK_MONOTONIC` now (ns): system-wide on Linux, so stamps compare across processes.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc_timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes a timespec; CLOCK_MONOTONIC (1) always exists on Linux.
    unsafe {
        clock_gettime(1, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[repr(C)]
struct libc_timespec {
    tv_sec: i64,
    tv_nsec: i64,
}

unsafe extern "C" {
    fn clock_gettime(clk: i32, ts: *mut libc_timespec) -> i32;
}
