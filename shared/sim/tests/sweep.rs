//! Monte Carlo sweeps (docs/sweep.md): a tiny sweep is deterministic, independent of the number
//! of jobs, its runs are `dp simulate`'s runs and its statistics are theirs; `--vary` draws
//! deterministic values inside its range and rejects bad keys and ranges by name; a sharded
//! sweep merged is the whole sweep byte for byte, and bad shards and merges are refused by name.

use dp_config::ScenarioBundle;
use dp_model::plant::VesselData;
use dp_sim::run::{RunOptions, simulate};
use dp_sim::sweep::shard::content_hash;
use dp_sim::sweep::{
    Plan, Prepared, Shard, SweepResult, Vary, aggregate, command_line, merge, metric_values, read_partials, run_shard,
    sweep, write_partial, write_sweep,
};
use std::path::{Path, PathBuf};

mod common;

use common::{data, scenario, scenario_path};

fn tiny(p: &Prepared, d: &VesselData, jobs: usize) -> SweepResult {
    sweep(p, d, &[1, 2, 3], Some(60.0), jobs, &|_, _| {}).unwrap()
}

#[test]
fn a_tiny_sweep_is_deterministic_and_its_statistics_are_those_of_the_runs() {
    let p = Prepared::new(&scenario_path("sea_state_2"), Vec::new()).unwrap();
    let d = data(&p.base);
    let a = tiny(&p, &d, 2);
    let b = tiny(&p, &d, 2);
    let c = tiny(&p, &d, 1);
    assert_eq!(a.stats, b.stats, "two sweeps differ");
    assert_eq!(a.stats, c.stats, "the number of jobs changed the numbers");
    assert_eq!(a.seeds, vec![1, 2, 3]);
    assert!(a.incomplete.is_empty());
    let evals = |s: &SweepResult| {
        s.runs
            .iter()
            .map(|r| (r.seed, r.metrics.evaluation))
            .collect::<Vec<_>>()
    };
    assert_eq!(evals(&a), evals(&b));
    // Each run is the run `dp simulate --seed S --duration 60` evaluates.
    let dir = tempfile::tempdir().unwrap();
    let mut individual = Vec::new();
    for (k, seed) in [1u64, 2, 3].into_iter().enumerate() {
        let opts = RunOptions {
            out: dir.path().join(seed.to_string()),
            seed: Some(seed),
            duration: Some(60.0),
            plots: false,
            output: Default::default(),
        };
        let m = simulate(&p.base, &d, &opts, &mut |_, _| {}).unwrap();
        assert_eq!(m.evaluation, a.runs[k].metrics.evaluation, "seed {seed}");
        assert_eq!(m.steps, a.runs[k].metrics.steps);
        individual.push(m);
    }
    // Seeds matter: the runs differ.
    assert_ne!(individual[0].evaluation.position, individual[1].evaluation.position);
    // Mean, std and worst of every metric are those of the individual runs.
    let values: Vec<_> = individual.iter().map(|m| metric_values(&m.evaluation)).collect();
    assert!(values[0].len() >= 40, "{} metrics", values[0].len());
    for (key, agg) in &a.stats {
        let col: Vec<(u64, f64)> = values.iter().zip([1u64, 2, 3]).map(|(v, s)| (s, v[key])).collect();
        let expect = aggregate(&col).unwrap();
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300);
        assert!(
            close(agg.mean, expect.mean) && close(agg.std, expect.std),
            "{key}: {agg:?} vs {expect:?}"
        );
        assert_eq!(
            (agg.worst, agg.worst_seed, agg.n),
            (expect.worst, expect.worst_seed, 3),
            "{key}"
        );
    }
    let x: Vec<f64> = values.iter().map(|v| v["position.x.signed_mean"]).collect();
    let mean = x.iter().sum::<f64>() / 3.0;
    let std = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
    let s = a.stats["position.x.signed_mean"];
    assert!(
        (s.mean - mean).abs() <= 1e-15 && (s.std - std).abs() <= 1e-15,
        "{s:?} vs {mean}, {std}"
    );
}

fn err(spec: &str) -> String {
    match Vary::parse(spec) {
        Err(e) => e.to_string(),
        Ok(v) => Prepared::new(&scenario_path("sea_state_2"), vec![v])
            .map(|_| ())
            .unwrap_err()
            .to_string(),
    }
}

#[test]
fn vary_errors_name_the_key() {
    for (spec, key, what) in [
        ("crane.max_lod_t=250..1000", "crane.max_lod_t", "unknown field"),
        ("crane.max_load_t=abc", "crane.max_load_t", "not lo..hi"),
        ("crane.max_load_t=900..100", "crane.max_load_t", "lo > hi"),
        ("crane.max_load_t=250..inf", "crane.max_load_t", "finite"),
        ("crane.max_load_t=250..5000", "crane.max_load_t", "rating"),
        (
            "environment.waves.hs_m=0.2..50",
            "environment.waves.hs_m",
            "out of range",
        ),
        (
            "environment.wavs.hs_m=0.2..0.5",
            "environment.wavs.hs_m",
            "unknown field",
        ),
        ("crane=1..2", "crane", "not a number"),
        (
            "sensors.position_sigma[7]=0.01..0.05",
            "sensors.position_sigma[7]",
            "out of range",
        ),
        ("seed=1..9", "seed", "sets the seed itself"),
    ] {
        let e = err(spec);
        assert!(e.contains(&format!("`{key}`")) && e.contains(what), "{spec}: {e}");
    }
    assert!(err("crane.max_load_t").contains("key=lo..hi"));
    // A key varied twice.
    let v = Vary::parse("crane.max_load_t=250..1000").unwrap();
    let e = Prepared::new(&scenario_path("sea_state_2"), vec![v.clone(), v])
        .unwrap_err()
        .to_string();
    assert!(e.contains("twice"), "{e}");
}

#[test]
fn vary_draws_each_runs_values_from_its_seed_inside_the_range() {
    let vary = [
        "crane.max_load_t=250..1000",
        "environment.waves.hs_m=0.2..0.5",
        "sensors.position_sigma[1]=0.01..0.05",
        "environment.waves.components=60..200",
    ]
    .map(|s| Vary::parse(s).unwrap())
    .to_vec();
    let p = Prepared::new(&scenario_path("sea_state_2"), vary).unwrap();
    let mut first = Vec::new();
    for seed in 1..=20u64 {
        let v = p.values(seed);
        assert_eq!(v, p.values(seed), "not deterministic");
        assert!((250.0..=1000.0).contains(&v[0]) && (0.2..=0.5).contains(&v[1]) && (0.01..=0.05).contains(&v[2]));
        let b = p.bundle_with(&v).unwrap();
        let s = &b.scenario;
        assert_eq!(s.crane.max_load_t, v[0]);
        assert_eq!(s.environment.waves.as_ref().unwrap().hs_m, v[1]);
        assert_eq!(s.sensors.position_sigma, [0.02, v[2], 0.001]);
        assert_eq!(s.environment.waves.as_ref().unwrap().components, v[3].round() as usize);
        // Everything else is the scenario file's.
        let mut back = s.clone();
        back.crane.max_load_t = p.base.scenario.crane.max_load_t;
        back.sensors = p.base.scenario.sensors.clone();
        back.environment.waves = p.base.scenario.environment.waves.clone();
        assert_eq!(back, p.base.scenario);
        first.push(v[0]);
    }
    // The draws spread over the range.
    let (lo, hi) = first
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
    assert!(lo < 400.0 && hi > 850.0, "{lo}..{hi}");
}

/// The prepared scenarios, their data and the plan of the sharding tests: two scenarios × seeds
/// 1–4, 20 s each, the crane load varied.
struct Grid {
    prepared: Vec<Prepared>,
    data: Vec<VesselData>,
    vary: Vec<Vary>,
}

impl Grid {
    fn new(range: &str) -> Self {
        let vary = vec![Vary::parse(&format!("crane.max_load_t={range}")).unwrap()];
        let prepared: Vec<Prepared> = ["sea_state_2", "sea_state_0"]
            .map(|n| Prepared::new(&scenario_path(n), vary.clone()).unwrap())
            .to_vec();
        let data = prepared.iter().map(|p| data(&p.base)).collect();
        Self { prepared, data, vary }
    }

    fn plan(&self) -> Plan<'_> {
        let files: Vec<String> = self.prepared.iter().map(|p| p.path.display().to_string()).collect();
        let command = command_line(&files, 4, Some(1), &self.vary, Some(20.0), None);
        Plan::new(
            &self.prepared,
            &self.data,
            vec![vec![1, 2, 3, 4]; 2],
            Some(20.0),
            command,
        )
        .unwrap()
    }
}

fn no_progress(_: usize, _: usize) {}

/// Every file under `dir`, relative, sorted.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_sharded_sweep_merged_is_the_whole_sweep_byte_for_byte() {
    let g = Grid::new("250..1000");
    let plan = g.plan();
    assert_eq!(plan.len(), 8);
    let tmp = tempfile::tempdir().unwrap();
    let (whole_dir, shard_dir, merged_dir) = (
        tmp.path().join("whole"),
        tmp.path().join("shards"),
        tmp.path().join("merged"),
    );
    let whole = run_shard(&plan, Shard::WHOLE, 2, &no_progress).unwrap();
    write_sweep(&merge(vec![(PathBuf::new(), whole)]).unwrap(), &whole_dir, true).unwrap();
    // Three shards on one job each, into one directory (as a job array on a shared disk).
    let mut sizes = Vec::new();
    for i in 1..=3 {
        let p = run_shard(&plan, Shard { index: i, count: 3 }, 1, &no_progress).unwrap();
        sizes.push(p.runs.iter().map(|r| r.index).collect::<Vec<_>>());
        let f = write_partial(&p, &shard_dir).unwrap();
        assert_eq!(f.file_name().unwrap(), format!("shard-{i}-of-3.json").as_str());
    }
    assert_eq!(sizes, [vec![0, 3, 6], vec![1, 4, 7], vec![2, 5]]);
    let merged = merge(read_partials(&[shard_dir]).unwrap()).unwrap();
    assert_eq!(merged.timing.shards.len(), 3);
    assert_eq!(merged.timing.runs.len(), 8);
    write_sweep(&merged, &merged_dir, true).unwrap();

    let files = files_under(&whole_dir);
    assert_eq!(files, files_under(&merged_dir), "different files");
    // 2 scenarios × (4 metrics.json, sweep.md, sweep.json, sweep.png, sweep.svg), the summary's
    // md/json/png/svg, timing.json.
    assert_eq!(files.len(), 2 * 8 + 4 + 1, "{files:?}");
    for f in &files {
        let (a, b) = (
            std::fs::read(whole_dir.join(f)).unwrap(),
            std::fs::read(merged_dir.join(f)).unwrap(),
        );
        if f == Path::new("timing.json") {
            continue; // the wall clock: documented as the one file that differs
        }
        assert!(!a.is_empty(), "{}: empty", f.display());
        assert!(
            a == b,
            "{}: the merged file differs from the whole sweep's",
            f.display()
        );
    }
    // Not vacuous: the runs differ by seed and by the varied load, and the tables hold them.
    let run = |s: &str, seed: u64| {
        std::fs::read_to_string(whole_dir.join(format!("{s}/runs/seed_{seed}/metrics.json"))).unwrap()
    };
    assert_ne!(run("sea_state_2", 1), run("sea_state_2", 2));
    assert_ne!(run("sea_state_2", 1), run("sea_state_0", 1));
    assert!(!run("sea_state_2", 1).contains("wall_clock"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole_dir.join("sea_state_2/sweep.json")).unwrap()).unwrap();
    let loads: Vec<f64> = json["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["values"]["crane.max_load_t"].as_f64().unwrap())
        .collect();
    assert_eq!(loads.len(), 4);
    assert!(
        loads.iter().all(|l| (250.0..=1000.0).contains(l)) && loads[0] != loads[1],
        "{loads:?}"
    );
    let summary = std::fs::read_to_string(whole_dir.join("summary.md")).unwrap();
    assert!(
        summary.contains("--seeds 4 --first-seed 1 --vary crane.max_load_t=250..1000 --duration 20`"),
        "{summary}"
    );
    // The sweep run whole is the sweep of one scenario at a time (same code as before sharding).
    let alone = sweep(&g.prepared[0], &g.data[0], &[1, 2, 3, 4], Some(20.0), 2, &no_progress).unwrap();
    assert_eq!(merged.results[0].stats, alone.stats);
    assert_eq!(merged.results[0].runs, alone.runs);
}

/// The error of merging `parts` (files).
fn merge_err(parts: &[PathBuf]) -> String {
    match read_partials(parts) {
        Err(e) => e.to_string(),
        Ok(p) => merge(p).map(|_| ()).unwrap_err().to_string(),
    }
}

#[test]
fn bad_shards_and_bad_merges_are_refused_by_name() {
    for (spec, what) in [
        ("0/3", "counts from 1"),
        ("4/3", "more than N"),
        ("1/0", "N is 0"),
        ("3", "no `/`"),
        ("a/3", "not a whole number"),
        ("1/-2", "not a whole number"),
    ] {
        let e = Shard::parse(spec).unwrap_err().to_string();
        assert!(
            e.contains(&format!("--shard `{spec}`")) && e.contains(what),
            "{spec}: {e}"
        );
    }
    assert_eq!(Shard::parse(" 2 / 8").unwrap(), Shard { index: 2, count: 8 });
    // N shards are disjoint and cover the grid, for any N up to the grid's size.
    for n in 1..=9 {
        let mut all: Vec<usize> = (1..=n).flat_map(|i| Shard { index: i, count: n }.cells(9)).collect();
        all.sort();
        assert_eq!(all, (0..9).collect::<Vec<_>>(), "N = {n}");
    }

    let g = Grid::new("250..1000");
    let plan = g.plan();
    let e = run_shard(&plan, Shard { index: 9, count: 9 }, 1, &no_progress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--shard 9/9") && e.contains("at most 8"), "{e}");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let shard = |plan: &Plan, i: usize, n: usize, to: &str| {
        write_partial(
            &run_shard(plan, Shard { index: i, count: n }, 1, &no_progress).unwrap(),
            &dir.join(to),
        )
        .unwrap()
    };
    let s1 = shard(&plan, 1, 3, "a");
    let s2 = shard(&plan, 2, 3, "a");
    let s3 = shard(&plan, 3, 3, "b");
    assert!(merge(read_partials(&[s1.clone(), s2.clone(), s3.clone()]).unwrap()).is_ok());

    // A missing shard.
    let e = merge_err(&[dir.join("a")]);
    assert!(e.contains("shard(s) 3/3 missing") && e.contains("have 2 of 3"), "{e}");
    // A shard twice (a copy under another name).
    let copy = dir.join("b/shard-1-of-3.json");
    std::fs::copy(&s1, &copy).unwrap();
    let e = merge_err(&[dir.join("a"), dir.join("b")]);
    assert!(
        e.contains("shard 1/3 given twice")
            && e.contains(&s1.display().to_string())
            && e.contains(&copy.display().to_string()),
        "{e}"
    );
    std::fs::remove_file(&copy).unwrap();
    // Mixed sweeps: another --vary range, other seeds, another N.
    let other = Grid::new("300..900");
    let o2 = shard(&other.plan(), 2, 3, "other");
    let e = merge_err(&[s1.clone(), o2.clone(), s3.clone()]);
    assert!(
        e.contains(&o2.display().to_string())
            && e.contains("not the same sweep")
            && e.contains("--vary crane.max_load_t=300..900"),
        "{e}"
    );
    let files: Vec<String> = g.prepared.iter().map(|p| p.path.display().to_string()).collect();
    let five = Plan::new(
        &g.prepared,
        &g.data,
        vec![vec![1, 2, 3, 4, 5]; 2],
        Some(20.0),
        command_line(&files, 5, Some(1), &g.vary, Some(20.0), None),
    )
    .unwrap();
    let f2 = shard(&five, 2, 3, "five");
    let e = merge_err(&[s1.clone(), f2.clone(), s3.clone()]);
    assert!(e.contains("not the same sweep") && e.contains("5 seeds (1–5)"), "{e}");
    let n2 = shard(&plan, 2, 2, "n2");
    let e = merge_err(&[s1.clone(), n2.clone(), s3.clone()]);
    assert!(e.contains(&n2.display().to_string()) && e.contains("same N"), "{e}");
    // A partial that lost a run, one with a foreign run, another dp version.
    let edit = |from: &Path, name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(from).unwrap()).unwrap();
        f(&mut v);
        let to = dir.join(name);
        std::fs::create_dir_all(&to).unwrap();
        let to = to.join(from.file_name().unwrap());
        std::fs::write(&to, serde_json::to_string(&v).unwrap()).unwrap();
        to
    };
    let lost = edit(&s2, "lost", &|v| {
        v["runs"].as_array_mut().unwrap().remove(1);
    });
    let e = merge_err(&[s1.clone(), lost.clone(), s3.clone()]);
    assert!(
        e.contains(&lost.display().to_string()) && e.contains("missing: [4]"),
        "{e}"
    );
    let foreign = edit(&s2, "foreign", &|v| {
        v["runs"][1]["index"] = 5.into();
    });
    let e = merge_err(&[s1.clone(), foreign.clone(), s3.clone()]);
    assert!(e.contains("missing: [4]; not its own: [5]"), "{e}");
    let old = edit(&s2, "old", &|v| {
        v["identity"]["dp_version"] = "0.0.1".into();
    });
    let e = merge_err(&[s1.clone(), old.clone(), s3.clone()]);
    assert!(
        e.contains(&old.display().to_string()) && e.contains("written by dp 0.0.1"),
        "{e}"
    );
    // Not a partial at all; a directory without partials; a file that is not there.
    std::fs::write(dir.join("shard-1-of-1.json"), "{}").unwrap();
    let e = merge_err(&[dir.join("shard-1-of-1.json")]);
    assert!(
        e.contains("shard-1-of-1.json") && e.contains("not a sweep partial"),
        "{e}"
    );
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = merge_err(std::slice::from_ref(&empty));
    assert!(
        e.contains(&empty.display().to_string()) && e.contains("no shard-I-of-N.json"),
        "{e}"
    );
    let e = merge_err(&[dir.join("nope.json")]);
    assert!(e.contains("nope.json") && e.contains("cannot read"), "{e}");
}

#[test]
fn the_content_hash_follows_the_inputs_not_their_paths() {
    let base = scenario("sea_state_2");
    let d = data(&base);
    let h = content_hash(&base, &d);
    assert_eq!(h.len(), 64);
    assert_eq!(h, content_hash(&base, &d.clone()));
    // The same files read from another place: a copy of the scenario next to links to the
    // vessel and gain folders.
    let tmp = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::fs::create_dir_all(tmp.path().join("scenarios")).unwrap();
    for sub in ["vessels", "gains"] {
        std::os::unix::fs::symlink(root.join("config").join(sub), tmp.path().join(sub)).unwrap();
    }
    let copy = tmp.path().join("scenarios/sea_state_2.toml");
    std::fs::copy(scenario_path("sea_state_2"), &copy).unwrap();
    let moved = ScenarioBundle::load(&copy).unwrap();
    assert_ne!(moved.scenario_path, base.scenario_path);
    assert_eq!(content_hash(&moved, &d), h, "the path changed the hash");
    // Any input that changes the runs changes it: a scenario value, a gain, the vessel data.
    let mut b = base.clone();
    b.scenario.duration_s += 1.0;
    assert_ne!(content_hash(&b, &d), h);
    let mut b = base.clone();
    b.gains.wave_filter.omega_o_rad_s[0] *= 1.01;
    assert_ne!(content_hash(&b, &d), h);
    let mut d2 = d.clone();
    d2.wind.rho_air *= 1.0 + 1e-15;
    assert_ne!(d2.wind.rho_air, d.wind.rho_air);
    assert_ne!(content_hash(&base, &d2), h);
}
