//! End to end: `dp capability … --watch` in tmux. The polar fills in while the study runs (the
//! screen shows some cells answered and others not), the finished table carries the answers
//! of the study's own capability.json, `q` closes the view with exit 0, and
//! `dp capability watch DIR --print` gives the same answers as text.

mod tmux_support;

use std::process::Command;
use std::time::Duration;
use tmux_support::{Tmux, has_tmux};

/// "k/N cells" on the screen.
fn cells_done(screen: &str) -> Option<(usize, usize)> {
    let i = screen.find(" cells ·")?;
    let head = &screen[..i];
    let word = head.rsplit(|c: char| c.is_whitespace()).next()?;
    let (k, n) = word.split_once('/')?;
    Some((k.parse().ok()?, n.parse().ok()?))
}

#[test]
fn the_polar_fills_in_while_the_study_runs_and_ends_with_its_answers() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    let dp = env!("CARGO_BIN_EXE_dp");
    // Six directions near head and stern seas (held to 10-11 m/s), one job: the cells
    // finish one after another over several seconds.
    let cmd = format!(
        "{dp} capability config/scenarios/capability/s175_500t.toml --directions 0,10,20,160,170,180 \
         --seeds 1 --tolerance 0.5 --intact-only --duration 400 --ramp 10 --settle 20 --failure-at 200 --jobs 1 \
         --no-plots --watch --out {}",
        out.display()
    );
    let tmux = Tmux::start(format!("dp-capwatch-{}", std::process::id()), 150, &cmd).polling(Duration::from_millis(50));
    tmux.wait_for("the polar", Duration::from_secs(60), |s| {
        s.contains("limiting wind speed").then_some(())
    });
    // Part-way: some cells answered, not all.
    let (k, n) = tmux.wait_for("a part-filled polar", Duration::from_secs(120), |s| {
        cells_done(s).filter(|(k, n)| *k > 0 && k < n)
    });
    assert_eq!(n, 6, "{k}/{n}");
    let screen = tmux.wait_for("the finished study", Duration::from_secs(300), |s| {
        (s.contains("6/6 cells") && s.contains("study finished")).then(|| s.to_string())
    });
    // The table's answers are the study's own.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("capability.json")).unwrap()).unwrap();
    let cells = json["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 6);
    let text = String::from_utf8(
        Command::new(dp)
            .args(["capability", "watch"])
            .arg(&out)
            .arg("--print")
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    for c in cells {
        let d = c["direction_deg"].as_f64().unwrap();
        let limit = format!("{:.2}", c["limit_m_s"].as_f64().unwrap());
        let row = screen
            .lines()
            .find(|l| l.contains(&format!("│{d:>5.0} ")))
            .unwrap_or_else(|| panic!("no row for {d}°:\n{screen}"));
        assert!(row.contains(&limit), "{d}°: {limit} m/s not in `{row}`");
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{d:>6} ")))
            .unwrap_or_else(|| panic!("{d}° not printed:\n{text}"));
        let by = c["limited_by"].as_str().unwrap();
        assert!(line.contains(&format!("{limit} ({by})")), "{line}");
    }
    assert!(text.contains("6/6 cells") && text.contains("done"), "{text}");
    tmux.keys(&["q"]);
    tmux.wait_for("exit 0", Duration::from_secs(20), |s| {
        s.contains("TUI-EXIT=0").then_some(())
    });
}
