//! While the TUI draws, stderr goes to the session log and a background thread's panic is
//! reported there and in the footer, not by restoring the terminal. Without the test harness:
//! it captures panic messages and `eprintln!` of its threads, which would hide where they go.

use dp_tui::terminal::{PanicRoute, StderrLog};
use dp_tui::update::Action;
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tui.log");
    let log = StderrLog::start(&path, true).unwrap();
    std::io::stderr().write_all(b"dp-bridge: a library's line\n").unwrap();

    let (tx, rx) = mpsc::channel();
    let ui_restored = Arc::new(AtomicBool::new(false));
    let flag = ui_restored.clone();
    let route = PanicRoute::install(
        std::thread::current().id(),
        move || flag.store(true, Ordering::SeqCst),
        tx,
    );

    // A background thread's panic: in the log and the footer; the terminal stays the TUI's.
    let t = std::thread::Builder::new()
        .name("dp-bridge-close".into())
        .spawn(|| panic!("zenoh says no"))
        .unwrap();
    assert!(t.join().is_err());
    let Ok(Action::Failed(text)) = rx.recv_timeout(Duration::from_secs(5)) else {
        panic!("no Failed action for the background panic");
    };
    assert!(text.contains("thread 'dp-bridge-close' panicked at"), "{text}");
    assert!(text.contains("zenoh says no"), "{text}");
    assert!(
        !ui_restored.load(Ordering::SeqCst),
        "a background panic restored the terminal"
    );

    // The drawing thread's panic restores the terminal first, and is not sent to the footer.
    let r = std::panic::catch_unwind(|| panic!("the loop failed"));
    assert!(r.is_err());
    assert!(
        ui_restored.load(Ordering::SeqCst),
        "the UI thread's panic left the terminal"
    );
    assert!(rx.try_recv().is_err(), "the UI thread's panic went to the footer");

    drop(route);
    drop(log);
    let text = std::fs::read_to_string(&path).unwrap();
    for line in ["dp-bridge: a library's line", "zenoh says no", "the loop failed"] {
        assert!(text.contains(line), "{line:?} missing from the session log:\n{text}");
    }
    // stderr is the real one again: the log no longer grows.
    std::io::stderr().write_all(b"after the session\n").unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    // A session that logged nothing leaves no file, even where the log is kept.
    let quiet = dir.path().join("quiet.log");
    drop(StderrLog::start(&quiet, true).unwrap());
    assert!(!quiet.exists(), "an empty session log was left behind");
    println!("session_log: stderr, background and UI-thread panics routed as documented");
}
