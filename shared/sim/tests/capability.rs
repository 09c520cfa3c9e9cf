//! DP capability (`dp_sim::capability`, docs/capability.md): the static answer against a hand
//! calculation, what a lost unit does to it, the failure transient, determinism, sharding and
//! bad input.

mod common;

use common::{data, scenario};
use dp_model::propulsion::Propulsion;
use dp_sim::capability::{
    Case, Criteria, EnvTable, Silent, StaticModel, Study, StudySpec, Timeline, merge, read_partials,
    statics::STATIC_TOLERANCE_M_S, write_outputs, write_partial,
};
use dp_sim::sweep::Shard;

const BASE: &str = "capability/s175_500t";

fn names(b: &dp_config::ScenarioBundle) -> Vec<String> {
    dp_sim::capability::unit_names(b)
}

#[test]
fn static_capability_in_head_wind_matches_the_hand_calculation() {
    // Wind only (a site table with no waves and no current), no crane load: from ahead the wind
    // pushes aft with X = ½ ρ_a V² C_DlAF,bow A_F (Blendermann at γ = 0: C_X = −C_DlAF,bow, no
    // sway, no yaw), and B_TA gives each propeller half of the surge command. The limit is where
    // a propeller needs its bollard thrust: ½ X = T_b ⇒ V = √(2 T_b / (½ ρ_a C_DlAF,bow A_F)).
    let mut b = scenario(BASE);
    b.scenario.crane.enabled = false;
    let d = data(&b);
    let m = StaticModel::new(&b, &d).unwrap();
    let table = EnvTable::site("test", &[[0.0, 0.0, 5.0, 0.0], [60.0, 0.0, 5.0, 0.0]]).unwrap();
    let r = m.limit("intact", None, &names(&b), 0.0, &table).unwrap();
    let tb = Propulsion::new(&b.vessel.propulsion, 0.01).bollard_thrust();
    let bl = &d.wind.blendermann;
    let hand = (2.0 * tb / (0.5 * d.wind.rho_air * bl.cd_l_af_bow * b.vessel.wind.frontal_area_m2)).sqrt();
    assert!(
        (r.limit_m_s / hand - 1.0).abs() < 0.01,
        "static {} m/s, hand {hand} m/s",
        r.limit_m_s
    );
    assert!(r.limiting_unit.starts_with("propeller"), "{}", r.limiting_unit);
    // The bollard thrust itself: 164 kN ± 5 % (docs/model.md §5, the propulsion test's figure).
    assert!((tb / 164.0e3 - 1.0).abs() < 0.05, "{tb}");
}

#[test]
fn the_static_crane_load_is_the_tension_times_the_tip_shift_over_the_wire() {
    // Unlevelled, 500 t: the pitch θ ≈ x_tip F / C55 swings the tip aft by ≈ z_tip θ (the tip is
    // 79 m above the keel origin, so a bow-up pitch moves it aft), the ship is held at the
    // set-point, and the wire leans: horizontal pull ≈ F · shift / l towards the bow. Within 5 %
    // (the hand figure ignores heave–pitch coupling and the wire's own lean).
    let b = scenario(BASE);
    let d = data(&b);
    let m = StaticModel::new(&b, &d).unwrap();
    let f = 500.0e3 * 9.81;
    let g55 = 5.0265e10;
    let theta = 115.0 * f / g55;
    let shift = 79.28 * theta;
    let hand = f * shift / 70.0;
    assert!(m.crane[0] > 0.0, "{:?}", m.crane);
    assert!(
        (m.crane[0] / hand - 1.0).abs() < 0.05,
        "static crane {} N, hand {hand} N",
        m.crane[0]
    );
    assert!(m.crane[1].abs() < 1e-6 * m.crane[0], "{:?}", m.crane);
}

#[test]
fn losing_a_unit_lowers_the_static_limit_where_it_served_and_not_elsewhere() {
    // The minimum-norm allocation (with the paper's B_TA the beam current alone saturates the
    // bow tunnels, so every beam limit is 0 m/s, intact or not: docs/capability.md).
    let mut b = scenario(BASE);
    dp_sim::capability::use_minimum_norm_allocation(&mut b);
    let d = data(&b);
    let m = StaticModel::new(&b, &d).unwrap();
    // Level 1 wind and waves with a 0.2 m/s current (Level 1's 0.75 m/s from the beam is 0.36 MN
    // of sway drag alone, which the 0.48 MN of the three tunnels cannot hold beside the crane's
    // pull and the drift, so every beam limit would be 0 m/s).
    let rows: Vec<[f64; 4]> = EnvTable::dnv_level1()
        .rows
        .iter()
        .map(|r| [r.wind_m_s, r.hs_m, r.tp_s, 0.2])
        .collect();
    let t = EnvTable::site("test", &rows).unwrap();
    let n = names(&b);
    let lim = |lost: Option<usize>, dir: f64| m.limit("c", lost, &n, dir, &t).unwrap().limit_m_s;
    let tunnel = n.iter().position(|u| u.starts_with("tunnel 1")).unwrap();
    let prop = n.iter().position(|u| u.starts_with("propeller port")).unwrap();
    // The bow tunnel serves sway and yaw: beam directions lose, head and stern keep their limit
    // (the loads there are pure surge, of which the allocation gives the tunnel nothing).
    for dir in [90.0, 270.0] {
        assert!(lim(Some(tunnel), dir) < lim(None, dir) - 0.1, "tunnel lost, {dir}°");
    }
    for dir in [0.0, 180.0] {
        let (lost, intact) = (lim(Some(tunnel), dir), lim(None, dir));
        assert!(
            (lost - intact).abs() <= 2.0 * STATIC_TOLERANCE_M_S,
            "tunnel lost, {dir}°: {lost} vs {intact}"
        );
    }
    // A propeller serves surge: head and stern lose; pure beam loads had no propeller share.
    for dir in [0.0, 180.0] {
        assert!(lim(Some(prop), dir) < lim(None, dir) - 0.1, "propeller lost, {dir}°");
    }
}

/// A small study: `dirs`, one seed, short runs.
fn small_spec(b: &dp_config::ScenarioBundle, dirs: &[f64], cases: Vec<Case>) -> StudySpec {
    let _ = b;
    StudySpec {
        directions_deg: dirs.to_vec(),
        seeds: vec![1],
        tolerance_m_s: 2.0,
        criteria: Criteria::default(),
        env: EnvTable::dnv_level1(),
        cases,
        timeline: Timeline {
            duration_s: 120.0,
            ramp_s: 20.0,
            settle_s: 40.0,
            failure_at_s: 60.0,
            detection_delay_s: 2.0,
        },
    }
}

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().to_string(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_study_is_deterministic_and_its_shards_merge_to_the_whole_byte_for_byte() {
    let b = scenario(BASE);
    let d = data(&b);
    let spec = small_spec(&b, &[0.0, 90.0], vec![Case::intact(), Case::lost("tunnel 1 (x 70 m)")]);
    let study = Study::new(&b, &d, spec, "dp capability test".into()).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let whole = |dir: &std::path::Path, jobs: usize| {
        let p = study.run_shard(Shard::WHOLE, jobs, &Silent).unwrap();
        let r = merge(vec![(String::new(), p)]).unwrap();
        write_outputs(&r, dir, false).unwrap();
        r
    };
    let a = whole(&tmp.path().join("a"), 2);
    whole(&tmp.path().join("b"), 1);
    let shards = tmp.path().join("shards");
    for i in 1..=3 {
        let p = study.run_shard(Shard { index: i, count: 3 }, 1, &Silent).unwrap();
        write_partial(&p, &shards).unwrap();
    }
    let merged = merge(read_partials(&[shards]).unwrap()).unwrap();
    write_outputs(&merged, &tmp.path().join("m"), false).unwrap();
    let fa = files(&tmp.path().join("a"));
    assert_eq!(fa.len(), 6, "capability.json, .md, .png, .svg, footprints.png, .svg");
    assert_eq!(fa, files(&tmp.path().join("b")), "the same study twice (2 jobs, 1 job)");
    assert_eq!(fa, files(&tmp.path().join("m")), "3 shards merged vs whole");
    // The answer is physical: held at some speed, limited by a named criterion below the top.
    assert_eq!(a.cells.len(), 4);
    for c in &a.cells {
        assert!(c.limit_m_s >= 0.0 && c.limit_m_s <= 32.6, "{c:?}");
        // One run of each cell keeps its track for the footprint plot: the failing run at the
        // lowest failing speed (else the last held at the limit), a point a second, starting
        // at the set-point.
        let tracked: Vec<_> = c.runs.iter().filter(|r| !r.track.is_empty()).collect();
        assert_eq!(tracked.len(), 1, "{}: {} tracked runs", c.direction_deg, tracked.len());
        let t = tracked[0];
        match c.failed_at_m_s {
            Some(w) => assert!(!t.passed && t.wind_m_s == w),
            None => assert!(t.passed && t.wind_m_s == c.limit_m_s),
        }
        assert!((t.track.len() as f64 - t.simulated_s).abs() <= 1.0, "a point a second");
        assert!(t.track[0][0].hypot(t.track[0][1]) < 0.5, "starts near the set-point");
    }
    // A missing shard is refused by name.
    let only = tmp.path().join("only");
    let p = study.run_shard(Shard { index: 1, count: 3 }, 1, &Silent).unwrap();
    write_partial(&p, &only).unwrap();
    let e = merge(read_partials(&[only]).unwrap()).unwrap_err().to_string();
    assert!(e.contains("2/3") && e.contains("missing"), "{e}");
}

#[test]
fn losing_the_stern_tunnel_in_beam_wind_the_offset_rises_then_settles_or_fails_with_the_time() {
    // A 10 m/s wind from starboard with a 0.2 m/s current and no waves (beam seas of the same
    // wind roll the ship and swing the 79 m high crane tip sideways: docs/capability.md), the
    // minimum-norm allocation; the stern-most tunnel (tunnel 3, x = 40 m) trips at 300 s and the
    // DP re-allocates 2 s later. The two tunnels left are both forward (x = 70, 55 m): a sway
    // force from them comes with a yaw moment of ≈ 62 m × Y that only the propellers' ±11 m
    // lever can balance, so the offset rises after the trip; it either settles, or the study's
    // judge marks the run failed with the time it left the footprint, after the trip, where the
    // intact vessel at the same speed stays inside it.
    let mut b = scenario(BASE);
    dp_sim::capability::use_minimum_norm_allocation(&mut b);
    let d = data(&b);
    let mut spec = small_spec(&b, &[90.0], vec![Case::lost("tunnel 3 (x 40 m)")]);
    spec.env = EnvTable::site("test", &[[0.0, 0.0, 5.0, 0.2], [32.6, 0.0, 5.0, 0.2]]).unwrap();
    // Judged on the footprint alone: the other limits out of reach.
    spec.criteria = Criteria {
        utilisation_mean: 10.0,
        utilisation_peak: 100.0,
        crane_error_kn: 1.0e5,
        ..Criteria::default()
    };
    spec.timeline = Timeline {
        duration_s: 900.0,
        ramp_s: 60.0,
        settle_s: 200.0,
        failure_at_s: 300.0,
        detection_delay_s: 2.0,
    };
    let study = Study::new(&b, &d, spec, "t".into()).unwrap();
    let rb = study.run_bundle(&Case::lost("tunnel 3 (x 40 m)"), 90.0, 10.0);
    let mut lp = dp_sim::ClosedLoop::new(&rb, &d, 1).unwrap();
    let mut offset = Vec::new();
    for _ in 0..(900.0 * 10.0) as usize {
        let r = lp.tick().unwrap();
        let e = r.truth.eta;
        offset.push((r.truth.t, e[0].hypot(e[1]), r.truth.units[4].thrust));
    }
    let window = |a: f64, z: f64| offset.iter().filter(move |(t, _, _)| *t >= a && *t < z);
    let before = window(200.0, 300.0).map(|x| x.1).fold(0.0, f64::max);
    let (t_peak, peak) = window(300.0, 900.0).fold((0.0, 0.0), |m, x| if x.1 > m.1 { (x.0, x.1) } else { m });
    let end = window(800.0, 900.0).map(|x| x.1).fold(0.0, f64::max);
    assert!(
        window(300.1, 900.0).all(|x| x.2 == 0.0),
        "the tripped tunnel delivers nothing"
    );
    assert!(window(200.0, 299.9).any(|x| x.2 != 0.0), "it worked before");
    eprintln!("before {before} m, peak {peak} m at {t_peak} s, last 100 s {end} m");
    assert!(
        peak > before * 1.2 && peak > before + 0.05,
        "offset rises after the trip: {before} m -> peak {peak} m at {t_peak} s"
    );
    let lost = study.run(&Case::lost("tunnel 3 (x 40 m)"), 90.0, 10.0, 1).unwrap();
    if t_peak < 800.0 && end < peak * 0.9 {
        assert!(lost.exceeded_at_s.is_none_or(|t| t >= 200.0), "{lost:?}");
    } else {
        assert_eq!(lost.limited_by.as_deref(), Some("--footprint-m"), "{lost:?}");
        let t = lost.exceeded_at_s.unwrap();
        assert!(
            t > 302.0 && t < 900.0,
            "left the footprint after the trip and re-allocation: {t} s"
        );
        let left = offset.iter().find(|x| x.1 > 3.0).unwrap().0;
        assert!(
            (left - t).abs() < 0.11,
            "the judge's time {t} s is when the offset passed 3 m, {left} s"
        );
        let intact = study.run(&Case::intact(), 90.0, 10.0, 1).unwrap();
        assert!(intact.values[0] < 3.0, "intact stays in the footprint: {intact:?}");
    }
}

#[test]
fn bad_input_is_refused_naming_the_key() {
    let b = scenario(BASE);
    let d = data(&b);
    let ok = small_spec(&b, &[0.0], vec![Case::intact()]);
    let err = |s: StudySpec| Study::new(&b, &d, s, "t".into()).err().expect("refused").to_string();
    let mut s = ok.clone();
    s.directions_deg.clear();
    let e = err(s);
    assert!(e.starts_with("--directions") && e.contains("empty"), "{e}");
    for (k, key) in dp_sim::capability::KEYS.iter().enumerate() {
        for v in [0.0, -1.0] {
            let mut s = ok.clone();
            match k {
                0 => s.criteria.footprint_m = v,
                1 => s.criteria.heading_deg = v,
                2 => s.criteria.utilisation_mean = v,
                3 => s.criteria.utilisation_peak = v,
                _ => s.criteria.crane_error_kn = v,
            }
            let e = err(s);
            assert!(e.starts_with(key) && e.contains("> 0"), "{key} = {v}: {e}");
        }
    }
    let mut s = ok.clone();
    s.cases.push(Case::lost("azimuth 9"));
    let e = err(s);
    assert!(
        e.starts_with("--failure") && e.contains("`azimuth 9`") && e.contains("`tunnel 1 (x 70 m)`"),
        "{e}"
    );
    let e = EnvTable::site(
        "--site-table s.csv",
        &[[0.0, 0.0, 4.0, 0.5], [12.0, 3.0, 8.0, 0.5], [10.0, 4.0, 9.0, 0.5]],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("--site-table s.csv row 3") && e.contains("increasing wind"),
        "{e}"
    );
    // The scenario's own [failure] naming a unit the vessel lacks: a located error on the key.
    let text = std::fs::read_to_string(common::scenario_path(BASE)).unwrap()
        + "\n[failure]\nunit = \"azimuth 9\"\nat_s = 100.0\n";
    let e = dp_config::ScenarioBundle::from_source(&common::scenario_path(BASE), &text)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("key `failure.unit`") && e.contains("`azimuth 9` is not a thruster"),
        "{e}"
    );
}
