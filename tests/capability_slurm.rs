//! `dp capability` on a real batch scheduler: a single-node Slurm cluster (Debian's `slurm-wlm`
//! and `munge`, which `.ci/run` installs) is started in a temporary directory, the study is
//! submitted as a job array (`sbatch --array=1-N`, one `--shard I/N` per task), merged by a job
//! that depends on the array (`--dependency=afterok`), and the merged files must equal the
//! one-machine study byte for byte. Skips, saying why, when slurmctld, slurmd, sbatch or munged
//! are not installed. Needs root (slurmd runs jobs as the submitting user; munged's key).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn which(p: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .chain(["/usr/sbin".into(), "/sbin".into()])
        .map(|d| d.join(p))
        .find(|f| f.is_file())
}

/// The small study: two directions, the intact case and one failure, one seed, 60 s runs.
const STUDY: [&str; 18] = [
    "config/scenarios/capability/s175_500t.toml",
    "--directions",
    "0,90",
    "--seeds",
    "1",
    "--tolerance",
    "4",
    "--failure",
    "tunnel 1 (x 70 m)",
    "--duration",
    "60",
    "--ramp",
    "10",
    "--settle",
    "20",
    "--failure-at",
    "40",
    "--no-plots",
];

fn run(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "{cmd:?} failed: {text}");
    text
}

fn hostname() -> String {
    run(Command::new("hostname").arg("-s")).trim().to_string()
}

/// Writes slurm.conf for one node with `cpus` CPUs, state and logs under `dir`.
fn slurm_conf(dir: &Path, cpus: usize) -> PathBuf {
    let host = hostname();
    let conf = dir.join("slurm.conf");
    let d = dir.display();
    std::fs::write(
        &conf,
        format!(
            "ClusterName=dpcap\nSlurmctldHost={host}\nSlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\n\
             StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\n\
             SlurmdPidFile={d}/slurmd.pid\nSlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
             SlurmctldPort=16817\nSlurmdPort=16818\nProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
             SchedulerType=sched/backfill\nSelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\n\
             ReturnToService=2\nMpiDefault=none\nJobAcctGatherType=jobacct_gather/none\n\
             NodeName={host} CPUs={cpus} State=UNKNOWN\nPartitionName=main Nodes={host} Default=YES MaxTime=INFINITE State=UP\n"
        ),
    )
    .unwrap();
    for sub in ["state", "spool"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    conf
}

/// The pid files of the daemons the test started: each is killed by its pid when the test ends,
/// also when it fails half-way (a daemon left running would hold the ports for the next run).
struct Daemons(Vec<PathBuf>);

impl Drop for Daemons {
    fn drop(&mut self) {
        for f in &self.0 {
            if let Some(pid) = std::fs::read_to_string(f)
                .ok()
                .and_then(|t| t.trim().parse::<u32>().ok())
            {
                let _ = Command::new("kill").arg(pid.to_string()).status();
            }
        }
    }
}

#[test]
fn a_slurm_job_array_and_a_dependent_merge_give_the_one_machine_study() {
    for tool in ["slurmctld", "slurmd", "sbatch", "squeue", "munged"] {
        if which(tool).is_none() {
            eprintln!("SKIP: `{tool}` is not installed (apt-get install -y slurm-wlm munge)");
            return;
        }
    }
    let dp = env!("CARGO_BIN_EXE_dp");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // The one-machine study.
    let whole = dir.join("whole");
    run(Command::new(dp)
        .current_dir(root())
        .arg("capability")
        .args(STUDY)
        .arg("--out")
        .arg(&whole));
    // munge: a key and a daemon with its socket in the temporary directory.
    let munge_dir = dir.join("munge");
    std::fs::create_dir_all(&munge_dir).unwrap();
    let key = munge_dir.join("munge.key");
    std::fs::write(&key, [7u8; 1024]).unwrap();
    run(Command::new("chmod").arg("600").arg(&key));
    let socket = munge_dir.join("munge.socket");
    run(Command::new(which("munged").unwrap())
        .arg("--force")
        .arg("--key-file")
        .arg(&key)
        .arg("--socket")
        .arg(&socket)
        .arg("--pid-file")
        .arg(munge_dir.join("munged.pid"))
        .arg("--log-file")
        .arg(munge_dir.join("munged.log"))
        .arg("--seed-file")
        .arg(munge_dir.join("munged.seed")));
    let mut daemons = Daemons(vec![munge_dir.join("munged.pid")]);
    let conf = slurm_conf(dir, 2);
    let env = |c: &mut Command| {
        c.env("SLURM_CONF", &conf);
    };
    // slurmctld and slurmd find munge through the socket named in the plugin's option: the
    // default socket path is used unless AuthInfo names it.
    let mut text = std::fs::read_to_string(&conf).unwrap();
    text.push_str(&format!("AuthInfo=socket={}\n", socket.display()));
    std::fs::write(&conf, text).unwrap();
    for daemon in ["slurmctld", "slurmd"] {
        let mut c = Command::new(which(daemon).unwrap());
        env(&mut c);
        run(c.arg("-f").arg(&conf));
        let pid_file = dir.join(format!("{daemon}.pid"));
        daemons.0.push(pid_file.clone());
        let start = Instant::now();
        // The daemon writes its pid file after creating it: wait for a whole number in it.
        loop {
            if std::fs::read_to_string(&pid_file).is_ok_and(|t| t.trim().parse::<u32>().is_ok()) {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "{daemon} did not start; its log is in {}",
                dir.display()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
    // slurmctld answers once it has read its state and slurmd has registered: wait for the node.
    let start = Instant::now();
    loop {
        let mut c = Command::new("sinfo");
        env(&mut c);
        let o = c.args(["-h", "-o", "%T"]).output().unwrap();
        let state = String::from_utf8_lossy(&o.stdout).to_string();
        if o.status.success() && state.contains("idle") {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the node did not come up: {state} {}; slurmctld.log: {}; slurmd.log: {}",
            String::from_utf8_lossy(&o.stderr),
            std::fs::read_to_string(dir.join("slurmctld.log")).unwrap_or_default(),
            std::fs::read_to_string(dir.join("slurmd.log")).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    // The array: N = 3 shards into one shared directory, then the merge after the array.
    let shards = dir.join("shards");
    let merged = dir.join("merged");
    let script = dir.join("capability.sbatch");
    let quoted: Vec<String> = STUDY.iter().map(|a| format!("'{a}'")).collect();
    std::fs::write(
        &script,
        format!(
            "#!/bin/bash\n#SBATCH --job-name=dp-capability\n#SBATCH --array=1-3\n#SBATCH --output={d}/task-%A_%a.out\nset -euo pipefail\ncd {root}\n{dp} capability {args} --jobs 1 --shard \"${{SLURM_ARRAY_TASK_ID}}/3\" --out {shards}\n",
            d = dir.display(),
            root = root().display(),
            args = quoted.join(" "),
            shards = shards.display()
        ),
    )
    .unwrap();
    let mut c = Command::new("sbatch");
    env(&mut c);
    let jid = run(c.arg("--parsable").arg(&script)).trim().to_string();
    let mut c = Command::new("sbatch");
    env(&mut c);
    run(c
        .arg("--parsable")
        .arg(format!("--dependency=afterok:{jid}"))
        .arg(format!("--output={}/merge.out", dir.display()))
        .arg("--wrap")
        .arg(format!(
            "{dp} capability merge {} --out {} --no-plots",
            shards.display(),
            merged.display()
        )));
    let start = Instant::now();
    while !merged.join("capability.md").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "the Slurm jobs did not finish in 300 s; logs in {}",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    std::thread::sleep(Duration::from_millis(500));
    for f in ["capability.json", "capability.md"] {
        let a = std::fs::read(whole.join(f)).unwrap();
        let b = std::fs::read(merged.join(f)).unwrap();
        assert!(a == b, "{f}: the Slurm study differs from the one-machine study");
    }
    // The array's tasks wrote their progress into the one directory: `dp capability watch`
    // reads them as one study, every cell answered, every shard ended.
    let watch = run(Command::new(dp)
        .args(["capability", "watch"])
        .arg(&shards)
        .arg("--print"));
    assert!(
        watch.contains("4/4 cells") && watch.contains("shards ended 3/3") && watch.contains("done"),
        "{watch}"
    );
    drop(daemons);
}
