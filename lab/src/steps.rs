//! `dp-lab steps`: the plant step (RK4 over one plant step) and the observer step (eqs. 35–42)
//! of the scenario, warm, against the targets set for them (plant ≤ 1.5 µs, observer ≤ 45 ns,
//! medians). The scenario's roles run to a
//! warm time (`dp_model::warm`, 800 s: in the shipped scenarios the crane load is on), then each
//! step is replayed on a fresh copy of the warm state with the inputs the loop fed it, in
//! rounds; the figure is the per-step time of each round, median and best over the rounds.
//! Criterion (`cargo bench -p dp-model --bench steps`) gives the same figures with confidence
//! intervals; this is the same figure from a built binary. Printed, never asserted.

use crate::acc::{machine, machine_line};
use crate::{scenario, write_study};
use anyhow::{Result, anyhow};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (TOML); relative paths also resolve from the repository root.
    #[arg(default_value = "sea_state_2")]
    pub scenario: PathBuf,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/lab")]
    pub out: PathBuf,
}

pub fn run(a: &Args) -> Result<()> {
    let bundle = ScenarioBundle::load(&scenario(&a.scenario)?).map_err(|e| anyhow!("{e}"))?;
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    eprintln!("dp-lab: the plant step and the observer step, warm ...");
    let st = study(&bundle, &data)?;
    let m = machine();
    let md = format!(
        "# Plant and observer step (dp-lab steps)

{}{}",
        machine_line(&m),
        st.markdown()
    );
    let mut json = st.json();
    json["machine"] = m;
    eprint!("{}", st.summary());
    write_study(&a.out, "steps", &md, &json)
}

/// The targets (ns per step, median).
pub const TARGET_PLANT_NS: f64 = 1500.0;
pub const TARGET_OBSERVER_NS: f64 = 45.0;

const WARM_S: f64 = 800.0;
const TICKS: usize = 2000;
const ROUNDS: usize = 31;
const PLANT_STEPS: usize = 2000;
const OBSERVER_STEPS: usize = 20_000;

/// Per-step times (ns) of every round.
pub struct StepStudy {
    plant_ns: Vec<f64>,
    observer_ns: Vec<f64>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

fn best(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

pub fn study(bundle: &ScenarioBundle, data: &VesselData) -> Result<StepStudy> {
    let w = dp_model::warm::warm_with(bundle, data, WARM_S, TICKS, |_, _, _| {})
        .map_err(|e| anyhow!("dp-lab steps: {e}"))?;
    let (mut plant_ns, mut observer_ns) = (Vec::with_capacity(ROUNDS), Vec::with_capacity(ROUNDS));
    let mut plant = w.plant.clone();
    let mut obs = w.observer.clone();
    for _ in 0..ROUNDS {
        plant.clone_from(&w.plant);
        let t0 = Instant::now();
        w.replay_plant(&mut plant, PLANT_STEPS);
        plant_ns.push(t0.elapsed().as_nanos() as f64 / PLANT_STEPS as f64);
        obs.clone_from(&w.observer);
        let t0 = Instant::now();
        std::hint::black_box(w.replay_observer(&mut obs, OBSERVER_STEPS).map_err(|e| anyhow!(e))?);
        observer_ns.push(t0.elapsed().as_nanos() as f64 / OBSERVER_STEPS as f64);
    }
    Ok(StepStudy { plant_ns, observer_ns })
}

impl StepStudy {
    fn rows(&self) -> [(&'static str, &Vec<f64>, f64, usize); 2] {
        [
            (
                "plant step (RK4, one plant step)",
                &self.plant_ns,
                TARGET_PLANT_NS,
                PLANT_STEPS,
            ),
            (
                "observer step (eqs. 35–42)",
                &self.observer_ns,
                TARGET_OBSERVER_NS,
                OBSERVER_STEPS,
            ),
        ]
    }

    pub fn markdown(&self) -> String {
        let mut s = format!(
            "\n{ROUNDS} rounds from the warm state ({WARM_S:.0} s of the \
             scenario), each a fresh copy replaying the loop's inputs; per-step time of a round.\n\n\
             | step | steps per round | median (ns) | best (ns) | target | met? |\n|---|---|---|---|---|---|\n"
        );
        for (name, v, target, n) in self.rows() {
            let m = median(v);
            s.push_str(&format!(
                "| {name} | {n} | {m:.1} | {:.1} | ≤ {target:.0} ns median | {} |\n",
                best(v),
                if m <= target { "yes" } else { "no" }
            ));
        }
        s
    }

    pub fn summary(&self) -> String {
        let mut s = String::new();
        for (name, v, target, _) in self.rows() {
            let m = median(v);
            s.push_str(&format!(
                "  {name:<33} median {m:>8.1} ns, best {:>8.1} ns, target <= {target:.0} ns{}\n",
                best(v),
                if m <= target { "" } else { "  (target missed)" }
            ));
        }
        s
    }

    pub fn json(&self) -> Value {
        let one = |v: &Vec<f64>, target: f64, n: usize| {
            json!({
                "steps_per_round": n,
                "rounds_ns_per_step": v,
                "median_ns": median(v),
                "best_ns": best(v),
                "target_median_ns": target,
                "within_target": median(v) <= target,
            })
        };
        json!({
            "warm_s": WARM_S,
            "plant": one(&self.plant_ns, TARGET_PLANT_NS, PLANT_STEPS),
            "observer": one(&self.observer_ns, TARGET_OBSERVER_NS, OBSERVER_STEPS),
        })
    }
}
