//! The few POSIX pieces the pipeline needs beyond iceoryx2: a `signalfd` the launcher's WaitSet
//! wakes on (child exits, SIGINT, SIGTERM — no polling), the spawn of a child that dies with its
//! parent, and readable exit statuses.

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};
use std::io;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Child, Command, ExitStatus};

/// A non-blocking `signalfd` for a set of signals, which this thread blocks so that they are
/// delivered only through the descriptor, until the `SignalFd` is dropped (then the thread's
/// earlier signal mask is back). Attach it to a WaitSet like a listener.
pub struct SignalFd {
    fd: FileDescriptor,
    old_mask: libc::sigset_t,
}

impl std::fmt::Debug for SignalFd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SignalFd").field("fd", &self.fd).finish_non_exhaustive()
    }
}

impl Drop for SignalFd {
    fn drop(&mut self) {
        // SAFETY: the mask saved by `new` on this thread.
        unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &self.old_mask, std::ptr::null_mut()) };
    }
}

fn sigset(signals: &[i32]) -> libc::sigset_t {
    // SAFETY: sigset_t is plain data; sigemptyset/sigaddset initialise it.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for &s in signals {
            libc::sigaddset(&mut set, s);
        }
        set
    }
}

impl SignalFd {
    /// Blocks `signals` in the calling thread (call it before any other thread exists, so the
    /// whole process blocks them) and opens a descriptor that becomes readable when one arrives.
    pub fn new(signals: &[i32]) -> io::Result<Self> {
        let set = sigset(signals);
        let mut old_mask = sigset(&[]);
        // SAFETY: valid sigsets; the old mask is kept for `drop`.
        let rc = unsafe { libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old_mask) };
        if rc != 0 {
            return Err(io::Error::from_raw_os_error(rc));
        }
        let restore = |e: io::Error| {
            // SAFETY: the mask just saved.
            unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &old_mask, std::ptr::null_mut()) };
            e
        };
        // SAFETY: -1 creates a new descriptor for the blocked set.
        let raw = unsafe { libc::signalfd(-1, &set, libc::SFD_NONBLOCK | libc::SFD_CLOEXEC) };
        if raw < 0 {
            return Err(restore(io::Error::last_os_error()));
        }
        let fd = FileDescriptor::new(raw)
            .ok_or_else(|| restore(io::Error::other("signalfd returned an invalid descriptor")))?;
        Ok(Self { fd, old_mask })
    }

    /// Every signal that arrived since the last call (signals of one kind coalesce).
    pub fn drain(&self) -> Vec<i32> {
        let mut out = Vec::new();
        loop {
            // SAFETY: signalfd_siginfo is plain data and read writes at most its size.
            let mut info: libc::signalfd_siginfo = unsafe { std::mem::zeroed() };
            let n = unsafe {
                libc::read(
                    self.fd.native_handle(),
                    (&mut info as *mut libc::signalfd_siginfo).cast(),
                    std::mem::size_of::<libc::signalfd_siginfo>(),
                )
            };
            if n != std::mem::size_of::<libc::signalfd_siginfo>() as isize {
                break;
            }
            out.push(info.ssi_signo as i32);
        }
        out
    }
}

impl FileDescriptorBased for SignalFd {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for SignalFd {}

/// The CPUs this process may run on (ascending).
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity fills it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

fn cpu_set(cpus: &[usize]) -> libc::cpu_set_t {
    // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET initialise it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        set
    }
}

/// Restricts this process (its calling thread) to `cpus`.
pub fn pin_self(cpus: &[usize]) -> io::Result<()> {
    let set = cpu_set(cpus);
    // SAFETY: a valid cpu_set_t of the right size.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// The calling thread's nice value (Linux keeps one per thread).
pub fn nice() -> i32 {
    // SAFETY: getpriority has no memory-safety preconditions.
    unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) }
}

/// Sets the calling thread's nice value (raising it is always allowed; lowering it again needs
/// CAP_SYS_NICE or a matching RLIMIT_NICE).
pub fn set_nice(n: i32) -> io::Result<()> {
    // SAFETY: setpriority has no memory-safety preconditions.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, n) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` (1–99): it then runs before every
/// normal process on its CPU whenever it is runnable. Needs root, CAP_SYS_NICE or an `rtprio`
/// limit (EPERM otherwise).
pub fn set_fifo(priority: i32) -> io::Result<()> {
    let p = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: a valid sched_param; pid 0 is the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// Locks every page of the process in memory, now and later (`mlockall(MCL_CURRENT |
/// MCL_FUTURE)`), and touches `stack` bytes of stack so that they are mapped before the run: no
/// page fault in a tick. Needs CAP_IPC_LOCK or a large enough `memlock` limit.
pub fn lock_memory(stack: usize) -> io::Result<()> {
    // SAFETY: mlockall has no memory-safety preconditions.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(io::Error::last_os_error());
    }
    prefault_stack(stack);
    Ok(())
}

#[inline(never)]
fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 16 * 1024;
    let mut buf = [0u8; CHUNK];
    std::hint::black_box(&mut buf);
    if bytes > CHUNK {
        prefault_stack(bytes - CHUNK);
    }
}

/// Spawns `cmd` so that the child: is killed (SIGKILL) when this process dies
/// (`PR_SET_PDEATHSIG`, checked against a parent that died before the call), runs in its own
/// process group (a terminal's Ctrl-C reaches only the launcher, which stops the run in
/// order), and starts with an empty signal mask (the launcher blocks the signals its
/// `signalfd` reads). It inherits this process's CPU affinity.
pub fn spawn_bound_to_parent(cmd: &mut Command) -> io::Result<Child> {
    // SAFETY: getpid has no preconditions.
    let parent = unsafe { libc::getpid() };
    // SAFETY: the closure runs between fork and exec and calls only async-signal-safe functions.
    unsafe {
        cmd.pre_exec(move || {
            let empty = {
                let mut set: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut set);
                set
            };
            libc::pthread_sigmask(libc::SIG_SETMASK, &empty, std::ptr::null_mut());
            libc::setpgid(0, 0);
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    cmd.spawn()
}

/// Sends `signal` to `pid` (errors, e.g. an already reaped process, are ignored).
pub fn send_signal(pid: u32, signal: i32) {
    // SAFETY: kill has no memory-safety preconditions.
    unsafe {
        libc::kill(pid as libc::pid_t, signal);
    }
}

/// The usual name of a signal number.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGILL => "SIGILL",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGTERM => "SIGTERM",
        libc::SIGCHLD => "SIGCHLD",
        _ => "signal",
    }
}

/// "exited with code 3" / "was killed by signal 9 (SIGKILL)".
pub fn describe_exit(status: &ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(0), _) => "exited normally".to_string(),
        (Some(101), _) => "exited with code 101 (it panicked; its message is above)".to_string(),
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(s)) => format!("was killed by signal {s} ({})", signal_name(s)),
        (None, None) => format!("ended ({status})"),
    }
}

/// With `DP_TRACE=1` in the environment, prints `what` on stderr with the process name and
/// CLOCK_MONOTONIC in ms (for start-up and shutdown timing; silent otherwise).
pub fn trace(who: &str, what: &str) {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    if *ON.get_or_init(|| std::env::var_os("DP_TRACE").is_some_and(|v| v == "1")) {
        eprintln!("[{:.3} ms] {who}: {what}", dp_msgs::monotonic_ns() as f64 / 1e6);
    }
}
