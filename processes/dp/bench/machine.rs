//! The machine a benchmark ran on, for the record: CPU, cores, kernel, load, date, CPU time.

/// The machine, for the record.
pub struct Machine {
    pub cpu_model: String,
    pub cores: usize,
    pub allowed_cpus: Vec<usize>,
    pub mhz: Option<f64>,
    pub kernel: String,
}

pub fn machine() -> Machine {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| {
        info.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    Machine {
        cpu_model: field("model name").unwrap_or_else(|| "unknown".into()),
        cores: info.lines().filter(|l| l.starts_with("processor")).count(),
        allowed_cpus: dp_transport::sys::allowed_cpus(),
        mhz: field("cpu MHz").and_then(|v| v.parse().ok()),
        kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_default(),
    }
}

/// The 1-, 5- and 15-minute load averages.
pub fn loadavg() -> [f64; 3] {
    let s = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = s.split_whitespace().map(|x| x.parse().unwrap_or(f64::NAN));
    [
        v.next().unwrap_or(f64::NAN),
        v.next().unwrap_or(f64::NAN),
        v.next().unwrap_or(f64::NAN),
    ]
}

/// UTC date and time now, "YYYY-MM-DD HH:MM:SS UTC".
pub fn utc_now() -> String {
    let t = time::OffsetDateTime::now_utc();
    format!(
        "{:04}-{:02}-{:02} {:02}:{:02}:{:02} UTC",
        t.year(),
        u8::from(t.month()),
        t.day(),
        t.hour(),
        t.minute(),
        t.second()
    )
}

/// CPU time (user + system, ns) of this process and of its reaped children so far.
pub fn cpu_ns() -> (u64, u64) {
    let get = |who| {
        // SAFETY: getrusage fills the struct.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(who, &mut u) };
        let t = |tv: libc::timeval| tv.tv_sec as u64 * 1_000_000_000 + tv.tv_usec as u64 * 1000;
        t(u.ru_utime) + t(u.ru_stime)
    };
    (get(libc::RUSAGE_SELF), get(libc::RUSAGE_CHILDREN))
}
