//! The kernel's floor under a hand-over, beside the iceoryx2 ping-pong baseline: a ring of
//! processes (four, as `dp run`'s plant, sensors, observer and controller) that pass a token
//! round and nothing else. Each process has a 32-bit word of its own in shared memory (its own
//! cache line); it waits until its word holds the round, then stores the round into the next
//! process's word. Waiting is either
//!
//! - [`RingWait::Futex`]: sleep in `FUTEX_WAIT` on the word, and the sender calls `FUTEX_WAKE`:
//!   the least a process can do to hand work to another process that sleeps (every blocking
//!   transport, iceoryx2's Unix-datagram events included, does at least this much), or
//! - [`RingWait::Yield`]: poll the word with `sched_yield` between polls, and the sender only
//!   stores: the least a polling pipeline does, with as many pollers as it has on the CPUs.
//!
//! So a lockstep tick of four hops cannot cost less than one round of the ring.
//!
//! Process 0 (`dp-lab`) creates the words in a `memfd` that its children inherit, spawns
//! `dp-lab ring-peer --fd N --index J --ring R --wait W --count C` for J = 1..R, and for round
//! i stores i + 1 into process 1's word and waits for its own; one hop = round / R (with R = 2,
//! round trip / 2, as in the ping-pong).

use anyhow::{Context, Result, bail};
use dp_transport::latency::histogram;
use dp_transport::sys::{allowed_cpus, describe_exit, pin_self, spawn_bound_to_parent};
use hdrhistogram::Histogram;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// How a process of the ring waits for its word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RingWait {
    /// `FUTEX_WAIT` on the word; the sender stores and calls `FUTEX_WAKE`.
    Futex,
    /// Poll the word, `sched_yield` between polls; the sender only stores.
    Yield,
}

impl RingWait {
    pub fn name(self) -> &'static str {
        match self {
            RingWait::Futex => "futex",
            RingWait::Yield => "yield",
        }
    }
}

/// The ring's options.
#[derive(Debug, Clone)]
pub struct RingOptions {
    /// Processes in the ring, this one included (2: a ping-pong; 4: a lockstep tick).
    pub ring: usize,
    pub wait: RingWait,
    /// Measured rounds (after the warm-up).
    pub rounds: u64,
    /// Rounds before the measurement (not recorded).
    pub warmup: u64,
    /// Put every process of the ring on this CPU (as `dp run --pin on` does with its processes).
    pub cpu: Option<usize>,
}

/// What the ring measured.
pub struct RingResult {
    /// One hop: a round / the ring's processes (ns).
    pub hop: Histogram<u64>,
}

/// How the ring's other processes are named in messages.
const PEER: &str = "dp-lab ring-peer";
/// How long one wait lasts before the waiter checks that the ring is still there.
const SLICE: Duration = Duration::from_secs(1);
/// Longest wait for one turn before the ring is declared broken.
const TURN_TIMEOUT: Duration = Duration::from_secs(10);
/// Most processes in a ring: one 64-byte line per word in one page.
pub const MAX_RING: usize = LEN / LINE;

/// One page of shared memory (a `memfd`, inherited by the children) with one word per process,
/// each in a cache line of its own.
struct Shared {
    fd: OwnedFd,
    ptr: *mut libc::c_void,
}

const LEN: usize = 4096;
const LINE: usize = 64;

impl Shared {
    /// A new page; its descriptor is inherited across `exec` (no `MFD_CLOEXEC`).
    fn create() -> io::Result<Shared> {
        // SAFETY: a NUL-terminated name; flags 0.
        let fd = unsafe { libc::memfd_create(c"dp-ring".as_ptr(), 0) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: fd was just returned by memfd_create and is owned here.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        // SAFETY: a valid descriptor.
        if unsafe { libc::ftruncate(fd.as_raw_fd(), LEN as libc::off_t) } != 0 {
            return Err(io::Error::last_os_error());
        }
        Self::map(fd)
    }

    /// The page of an inherited descriptor.
    fn open(fd: RawFd) -> io::Result<Shared> {
        // SAFETY: fstat on any integer is safe; it fails with EBADF if it is no descriptor.
        let mut st: libc::stat = unsafe { std::mem::zeroed() };
        if unsafe { libc::fstat(fd, &mut st) } != 0 {
            return Err(io::Error::last_os_error());
        }
        if (st.st_size as usize) < LEN {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("descriptor {fd} is not the ring's page"),
            ));
        }
        // SAFETY: the descriptor exists (fstat) and was handed to this process to own.
        Self::map(unsafe { OwnedFd::from_raw_fd(fd) })
    }

    fn map(fd: OwnedFd) -> io::Result<Shared> {
        // SAFETY: a shared mapping of LEN bytes of a file at least that long.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                fd.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(io::Error::last_os_error());
        }
        Ok(Shared { fd, ptr })
    }

    /// Process `j`'s word.
    fn word(&self, j: usize) -> &AtomicU32 {
        assert!(j < MAX_RING);
        // SAFETY: the mapping is page-aligned and LEN bytes, so line j is in it and aligned; it
        // lives as long as self and is only ever accessed atomically (by the ring's processes).
        unsafe { &*((self.ptr as *mut u8).add(j * LINE) as *const AtomicU32) }
    }
}

impl Drop for Shared {
    fn drop(&mut self) {
        // SAFETY: ptr and LEN are the mapping made in `map`.
        unsafe { libc::munmap(self.ptr, LEN) };
    }
}

/// Waits until `word` holds `want` (sleeping in `FUTEX_WAIT`, or polling with `sched_yield`)
/// for at most `slice`; false if `slice` passed without it.
fn wait_turn(word: &AtomicU32, want: u32, how: RingWait, slice: Duration) -> bool {
    let ts = libc::timespec {
        tv_sec: slice.as_secs() as libc::time_t,
        tv_nsec: slice.subsec_nanos() as libc::c_long,
    };
    let start = Instant::now();
    loop {
        let v = word.load(Ordering::Acquire);
        if v == want {
            return true;
        }
        if start.elapsed() >= slice {
            return false;
        }
        match how {
            // SAFETY: word is a valid, aligned u32 in a shared mapping; the kernel sleeps only
            // while it still holds v (no lost wake-up). A shared (not PRIVATE) futex: the ring
            // is several processes.
            RingWait::Futex => unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    word.as_ptr(),
                    libc::FUTEX_WAIT,
                    v,
                    &ts as *const libc::timespec,
                    std::ptr::null::<u32>(),
                    0,
                );
            },
            RingWait::Yield => std::thread::yield_now(),
        }
    }
}

/// Gives `word` the value `next` and, with futex waiting, wakes its waiter.
fn hand_over(word: &AtomicU32, next: u32, how: RingWait) {
    word.store(next, Ordering::Release);
    if how == RingWait::Futex {
        // SAFETY: as in wait_turn.
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                word.as_ptr(),
                libc::FUTEX_WAKE,
                1,
                std::ptr::null::<libc::timespec>(),
                std::ptr::null::<u32>(),
                0,
            )
        };
    }
}

/// The value of round `i` (0, the initial value, is no round).
fn round(i: u64) -> u32 {
    (i + 1) as u32
}

/// Runs the ring to the end.
pub fn run_ring(o: &RingOptions) -> Result<RingResult> {
    if !(2..=MAX_RING).contains(&o.ring) {
        bail!("a ring has 2 to {MAX_RING} processes (got {})", o.ring);
    }
    let peer = std::env::current_exe().context("finding this program (the ring's other processes)")?;
    let shared = Shared::create().context("creating the ring's shared page (memfd_create)")?;
    let saved = allowed_cpus();
    if let Some(cpu) = o.cpu {
        pin_self(&[cpu]).with_context(|| format!("pinning the ring to CPU {cpu}"))?;
    }
    let total = o.warmup + o.rounds;
    let mut children: Vec<Child> = Vec::new();
    let r = (|| -> Result<RingResult> {
        for j in 1..o.ring {
            let mut cmd = Command::new(&peer);
            cmd.arg("ring-peer")
                .arg("--fd")
                .arg(shared.fd.as_raw_fd().to_string())
                .arg("--index")
                .arg(j.to_string())
                .arg("--ring")
                .arg(o.ring.to_string())
                .arg("--wait")
                .arg(o.wait.name())
                .arg("--count")
                .arg(total.to_string())
                .stdin(Stdio::null());
            children.push(spawn_bound_to_parent(&mut cmd).with_context(|| format!("starting {}", peer.display()))?);
        }
        let r = lead(&shared, o, total, &mut children)?;
        for c in children.iter_mut() {
            let st = c.wait()?;
            if !st.success() {
                bail!("{} ring {}", PEER, describe_exit(&st));
            }
        }
        Ok(r)
    })();
    for c in children.iter_mut() {
        if r.is_err() {
            dp_transport::sys::send_signal(c.id(), libc::SIGKILL);
        }
        let _ = c.wait();
    }
    if o.cpu.is_some() && !saved.is_empty() {
        let _ = pin_self(&saved);
    }
    r
}

/// Process 0: starts each round, times it, waits for it to come back.
fn lead(shared: &Shared, o: &RingOptions, total: u64, children: &mut [Child]) -> Result<RingResult> {
    let (me, next) = (shared.word(0), shared.word(1));
    let mut hop = histogram();
    for i in 0..total {
        let t0 = dp_msgs::monotonic_ns();
        hand_over(next, round(i), o.wait);
        let mut waited = Duration::ZERO;
        while !wait_turn(me, round(i), o.wait, SLICE) {
            waited += SLICE;
            for c in children.iter_mut() {
                if let Some(st) = c.try_wait()? {
                    bail!("{} ring {} after {i} rounds", PEER, describe_exit(&st));
                }
            }
            if waited >= TURN_TIMEOUT {
                bail!("round {i} did not come back within {} s", TURN_TIMEOUT.as_secs());
            }
        }
        let t1 = dp_msgs::monotonic_ns();
        if i >= o.warmup {
            hop.saturating_record((t1.saturating_sub(t0) / o.ring as u64).max(1));
        }
    }
    Ok(RingResult { hop })
}

/// A ring process's command line: `dp-lab ring-peer ...` (given by [`run_ring`]).
#[derive(clap::Args, Debug)]
pub struct RingPeerArgs {
    /// The inherited descriptor of the shared page.
    #[arg(long)]
    pub fd: RawFd,
    /// This process's place in the ring (1..ring; 0 is the process that started it).
    #[arg(long)]
    pub index: usize,
    /// Processes in the ring.
    #[arg(long)]
    pub ring: usize,
    #[arg(long, value_enum)]
    pub wait: RingWait,
    /// Rounds to pass on before leaving.
    #[arg(long)]
    pub count: u64,
}

/// A process of the ring other than the first: passes every round on.
pub fn pass_on(a: &RingPeerArgs) -> Result<()> {
    if !(2..=MAX_RING).contains(&a.ring) || a.index == 0 || a.index >= a.ring {
        bail!("--index {} does not fit a ring of {}", a.index, a.ring);
    }
    let shared = Shared::open(a.fd).with_context(|| format!("mapping descriptor {}", a.fd))?;
    let (me, next) = (shared.word(a.index), shared.word((a.index + 1) % a.ring));
    for i in 0..a.count {
        let mut waited = Duration::ZERO;
        while !wait_turn(me, round(i), a.wait, SLICE) {
            waited += SLICE;
            if waited >= TURN_TIMEOUT {
                bail!("no round {i} within {} s", TURN_TIMEOUT.as_secs());
            }
        }
        hand_over(next, round(i), a.wait);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ring protocol among threads of one process, both ways of waiting: every round goes
    /// once round the ring in order, and a waiter whose turn never comes says so instead of
    /// hanging.
    #[test]
    fn rounds_go_round_in_order_and_a_missing_turn_times_out() {
        for how in [RingWait::Futex, RingWait::Yield] {
            let shared = Shared::create().unwrap();
            let (n, ring) = (500u64, 4usize);
            let words: Vec<&AtomicU32> = (0..ring).map(|j| shared.word(j)).collect();
            let words = &words;
            std::thread::scope(|s| {
                for j in 1..ring {
                    s.spawn(move || {
                        for i in 0..n {
                            assert!(wait_turn(words[j], round(i), how, Duration::from_secs(5)));
                            // The previous process has passed round i on, the next not yet.
                            assert_eq!(words[(j + 1) % ring].load(Ordering::Acquire), round(i) - 1);
                            hand_over(words[(j + 1) % ring], round(i), how);
                        }
                    });
                }
                for i in 0..n {
                    hand_over(words[1], round(i), how);
                    assert!(
                        wait_turn(words[0], round(i), how, Duration::from_secs(5)),
                        "{how:?} round {i}"
                    );
                }
            });
            for j in 0..ring {
                assert_eq!(words[j].load(Ordering::Acquire), round(n - 1));
            }
            let t0 = Instant::now();
            assert!(!wait_turn(words[0], 0, how, Duration::from_millis(20)));
            assert!(t0.elapsed() >= Duration::from_millis(20));
        }
    }

    #[test]
    fn a_ring_needs_two_to_max_ring_processes() {
        for ring in [0, 1, MAX_RING + 1] {
            let o = RingOptions {
                ring,
                wait: RingWait::Futex,
                rounds: 1,
                warmup: 0,
                cpu: None,
            };
            let e = run_ring(&o).err().expect("refused").to_string();
            assert!(e.contains(&format!("2 to {MAX_RING} processes (got {ring})")), "{e}");
        }
    }
}
