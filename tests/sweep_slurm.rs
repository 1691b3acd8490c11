//! Contract of `risc sweep --slurm` against a real Slurm (no mocks): a throw-away one-node
//! cluster on 127.0.0.1 (a private munged, slurmctld and slurmd with a generated
//! `slurm.conf`, all in a temp directory and stopped by PID at the end, also when the test
//! fails) runs a plan as one job array. One run is requeued mid-run (`scontrol requeue`,
//! i.e. SIGTERM) and one gets the time-limit warning (USR1, after which the task requeues
//! itself); both resume from their checkpoints, and every run's outputs match the local
//! sweep of the same plan byte for byte. A run with a bad config is reported as failed with
//! its error line while the others finish; submitting again while the array runs, or after
//! it finished, submits nothing.
//!
//! Needs Debian's `slurm-wlm` and `munge`; without them the test is skipped, unless
//! `RISC_REQUIRE_SLURM=1` (as `.ci/test-all` sets after installing them), where it fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The programs the cluster needs.
const PROGRAMS: [&str; 9] = [
    "munged",
    "mungekey",
    "slurmctld",
    "slurmd",
    "sbatch",
    "squeue",
    "scontrol",
    "scancel",
    "sinfo",
];

/// `name` on `PATH` (or in `/usr/sbin`, `/sbin`, where Debian puts the daemons).
fn find(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain([PathBuf::from("/usr/sbin"), PathBuf::from("/sbin")])
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A one-node Slurm cluster in a temp directory; dropping it cancels its jobs and stops
/// its daemons by PID.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    /// Starts the cluster, or `None` (skip) when Slurm is not installed and not required.
    fn start(dir: &Path) -> Option<Self> {
        let missing: Vec<&str> = PROGRAMS.into_iter().filter(|p| find(p).is_none()).collect();
        if !missing.is_empty() {
            let why = format!(
                "Slurm is not installed (missing {missing:?}): apt-get install slurm-wlm munge"
            );
            assert!(
                std::env::var("RISC_REQUIRE_SLURM").as_deref() != Ok("1"),
                "RISC_REQUIRE_SLURM=1: {why}"
            );
            eprintln!("skipped: {why}");
            return None;
        }
        let _ = std::fs::remove_dir_all(dir);
        for sub in ["state", "spool", "log"] {
            std::fs::create_dir_all(dir.join(sub)).expect("mkdir");
        }
        // The guard exists before the first daemon starts, so that a failure below stops
        // whatever did start.
        let cluster = Self {
            dir: dir.to_path_buf(),
            conf: dir.join("slurm.conf"),
        };
        cluster.start_munge();
        std::fs::write(&cluster.conf, cluster.config()).expect("slurm.conf");
        for (daemon, pid) in [("slurmctld", "slurmctld.pid"), ("slurmd", "slurmd.pid")] {
            let out = cluster.cmd(daemon).arg("-f").arg(&cluster.conf).output();
            let out = out.expect(daemon);
            assert!(out.status.success(), "{daemon}: {}", text(&out));
            cluster.wait_for_pid(pid);
        }
        cluster.wait_until_idle();
        Some(cluster)
    }

    /// A command of the cluster (its `SLURM_CONF`).
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(find(program).unwrap_or_else(|| PathBuf::from(program)));
        c.env("SLURM_CONF", &self.conf).stdin(Stdio::null());
        c
    }

    /// A private munged with its own key and socket (a munged already running is left
    /// alone).
    fn start_munge(&self) {
        let d = &self.dir;
        let key = d.join("munge.key");
        let out = self.cmd("mungekey").arg("-c").arg("-k").arg(&key).output();
        let out = out.expect("mungekey");
        assert!(out.status.success(), "mungekey: {}", text(&out));
        let out = self
            .cmd("munged")
            .arg("--force")
            .arg(format!("--socket={}", d.join("munge.sock").display()))
            .arg(format!("--pid-file={}", d.join("munge.pid").display()))
            .arg(format!("--key-file={}", key.display()))
            .arg(format!("--log-file={}", d.join("log/munged.log").display()))
            .arg(format!("--seed-file={}", d.join("munge.seed").display()))
            .output()
            .expect("munged");
        assert!(out.status.success(), "munged: {}", text(&out));
        self.wait_for_pid("munge.pid");
    }

    /// `slurm.conf`: this host as the only node, on two free ports.
    fn config(&self) -> String {
        let host = Command::new("hostname")
            .arg("-s")
            .output()
            .expect("hostname");
        let host = String::from_utf8_lossy(&host.stdout).trim().to_string();
        let user = Command::new("id").arg("-un").output().expect("id");
        let user = String::from_utf8_lossy(&user.stdout).trim().to_string();
        let cpus = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        let port = || {
            std::net::TcpListener::bind("127.0.0.1:0")
                .and_then(|l| l.local_addr())
                .expect("a free port")
                .port()
        };
        let d = self.dir.display();
        format!(
            "ClusterName=risctest\nSlurmctldHost={host}(127.0.0.1)\nSlurmctldPort={}\n\
             SlurmdPort={}\nSlurmUser={user}\nSlurmdUser={user}\nAuthType=auth/munge\n\
             AuthInfo=socket={d}/munge.sock\nStateSaveLocation={d}/state\n\
             SlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\n\
             SlurmdPidFile={d}/slurmd.pid\nSlurmctldLogFile={d}/log/ctld.log\n\
             SlurmdLogFile={d}/log/d.log\nProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\nSchedulerType=sched/backfill\nSelectType=select/cons_tres\n\
             SelectTypeParameters=CR_Core\nReturnToService=2\nJobAcctGatherType=jobacct_gather/none\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=1000 State=UNKNOWN\n\
             PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            port(),
            port()
        )
    }

    fn wait_for_pid(&self, file: &str) {
        let t0 = Instant::now();
        while !self.dir.join(file).is_file() {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "{file} did not appear"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn wait_until_idle(&self) {
        let t0 = Instant::now();
        loop {
            let out = self
                .cmd("sinfo")
                .args(["--noheader", "--format=%t"])
                .output();
            let state = out.map(|o| text(&o)).unwrap_or_default();
            if state.trim() == "idle" {
                return;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the node did not come up: {state}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// This user's tasks in the queue: `JOB_INDEX STATE` lines.
    fn queue(&self) -> String {
        let out = self
            .cmd("squeue")
            .args(["--noheader", "--array", "--me", "--format=%i %T"])
            .output()
            .expect("squeue");
        text(&out)
    }

    fn scontrol(&self, args: &[&str]) -> Output {
        self.cmd("scontrol").args(args).output().expect("scontrol")
    }
}

/// Stops a process by PID (TERM, then KILL after 10 s).
fn stop_pid(pid: &str) {
    let alive = || Path::new(&format!("/proc/{pid}")).exists();
    let _ = Command::new("kill").args(["-TERM", pid]).status();
    let t0 = Instant::now();
    while alive() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    if alive() {
        let _ = Command::new("kill").args(["-KILL", pid]).status();
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Jobs first, so that no run outlives the cluster.
        let _ = self.cmd("scancel").arg("--me").status();
        let t0 = Instant::now();
        while !self.queue().trim().is_empty() && t0.elapsed() < Duration::from_secs(40) {
            std::thread::sleep(Duration::from_millis(200));
        }
        for file in ["slurmd.pid", "slurmctld.pid", "munge.pid"] {
            if let Ok(pid) = std::fs::read_to_string(self.dir.join(file)) {
                stop_pid(pid.trim());
            }
        }
    }
}

/// Four-rooms runs small enough for seconds, with evaluations and checkpoints every 250
/// steps.
const GRID_SETS: &str = r#"["agent.representation_net.channels=[4]", "agent.representation_net.mlp_layers=[8]", "agent.batch_size=16", "agent.min_replay_history=200", "test_frequency=250", "vis_frequency=500", "checkpoint_frequency=250"]"#;
/// A point-mass run of a few hundred steps.
const SAC_SETS: &str = r#"["sac.min_replay_history=100", "sac.hidden_units=[16, 16]", "sac.batch_size=16", "sac.trunk_dim=8", "test_frequency=100", "test_episodes=2", "test_max_steps=30", "checkpoint_frequency=100"]"#;

/// A plan with 4 four-rooms runs, a point-mass run and (with `broken`) a run whose config
/// is refused, writing to `out`.
fn plan(out: &Path, broken: bool) -> String {
    let mut plan = format!(
        "name = \"slurm-test\"\nout = {out:?}\n\n[slurm]\ncpus_per_run = 1\ntime_limit = \"30:00\"\n\
         signal_seconds = 60\nextra_sbatch = [\"--nice=0\"]\n\n\
         [[group]]\nmethods = [\"risc\", \"fbrl\"]\nseeds = [0, 1]\nsteps = 4000\nset = {GRID_SETS}\n\n\
         [[group]]\nenv = \"point-mass\"\nmethods = [\"risc\"]\nseeds = [0]\nsteps = 600\nset = {SAC_SETS}\n"
    );
    if broken {
        plan.push_str(
            "\n[[group]]\nlabel = \"broken\"\nmethods = [\"naive\"]\nseeds = [0]\nsteps = 300\nset = [\"test_episodes=0\"]\n",
        );
    }
    plan
}

const BROKEN: &str = "four-rooms-naive-paper-broken-s0";

fn risc(cluster: &Cluster) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_risc"));
    c.env("SLURM_CONF", &cluster.conf).stdin(Stdio::null());
    c
}

fn sweep(cluster: &Cluster, plan: &Path, flags: &[&str]) -> Output {
    risc(cluster)
        .arg("sweep")
        .arg(plan)
        .args(flags)
        .output()
        .expect("risc sweep")
}

fn lines_of(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

/// Waits until `dir` has a checkpoint and an evaluation beyond the first, i.e. the run is
/// well under way but far from its end.
fn wait_mid_run(dir: &Path) {
    let t0 = Instant::now();
    while !(dir.join("checkpoint.bin").is_file() && lines_of(&dir.join("eval.csv")) >= 2) {
        assert!(
            t0.elapsed() < Duration::from_secs(240),
            "{} did not get under way",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// After the task of `id` was requeued: starts it again at once (rather than after
/// Slurm's requeue delay), retrying while the requeue is still in progress.
fn restart_now(cluster: &Cluster, id: &str, dir: &Path) {
    let t0 = Instant::now();
    loop {
        let q = cluster.queue();
        let state = q
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{id} ")))
            .unwrap_or("gone")
            .trim()
            .to_string();
        if state == "PENDING" {
            let out = cluster.scontrol(&["update", &format!("JobId={id}"), "StartTime=now"]);
            if out.status.success() {
                return;
            }
        }
        // Done again already (a requeue that came after the last checkpoint).
        if state == "gone" && dir.join("summary.json").is_file() && t0.elapsed().as_secs() > 5 {
            return;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{id} was not requeued: {q}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn wait_for_empty_queue(cluster: &Cluster, limit: Duration) {
    let t0 = Instant::now();
    loop {
        let q = cluster.queue();
        if q.trim().is_empty() {
            return;
        }
        assert!(t0.elapsed() < limit, "the array did not finish: {q}");
        std::thread::sleep(Duration::from_millis(250));
    }
}

fn deterministic_summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v.as_object_mut().expect("object").remove("timing");
    v
}

fn assert_same_run(a: &Path, b: &Path) {
    for f in ["eval.csv", "phases.csv", "fig3.jsonl"] {
        let (x, y) = (std::fs::read(a.join(f)).ok(), std::fs::read(b.join(f)).ok());
        assert!(
            x.is_some() || f == "fig3.jsonl",
            "{} has no {f}",
            a.display()
        );
        assert!(x == y, "{f} differs: {} and {}", a.display(), b.display());
    }
    assert_eq!(
        deterministic_summary(a),
        deterministic_summary(b),
        "{}",
        a.display()
    );
}

#[test]
fn a_plan_runs_on_slurm_as_one_array_with_the_local_results() {
    let t_start = Instant::now();
    let root = std::env::temp_dir().join(format!("risc-sweep-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).expect("mkdir");
    let Some(cluster) = Cluster::start(&root.join("cluster")) else {
        let _ = std::fs::remove_dir_all(&root);
        return;
    };
    let (out, local_out) = (root.join("slurm-out"), root.join("local-out"));
    let plan_path = root.join("plan.toml");
    std::fs::write(&plan_path, plan(&out, true)).expect("plan");
    eprintln!("cluster up after {:.1} s", t_start.elapsed().as_secs_f64());

    // The dry run prints the array's script, submits nothing and refuses the bad config.
    let dry = sweep(&cluster, &plan_path, &["--slurm", "--dry-run"]);
    let listing = text(&dry);
    assert!(!dry.status.success(), "{listing}");
    for needle in [
        "would submit 6 runs",
        "#SBATCH --array=0-5",
        "#SBATCH --requeue",
        "#SBATCH --signal=B:USR1@60",
        "#SBATCH --time=30:00",
        "#SBATCH --nice=0",
        "sweep-task",
        &format!("invalid  {BROKEN}"),
    ] {
        assert!(listing.contains(needle), "{needle}: {listing}");
    }
    assert!(
        cluster.queue().trim().is_empty(),
        "a dry run submits nothing"
    );

    let first = sweep(&cluster, &plan_path, &["--slurm"]);
    let said = text(&first);
    assert!(first.status.success(), "{said}");
    let job = said
        .split("submitted job array ")
        .nth(1)
        .and_then(|s| s.split(':').next())
        .expect("a job id")
        .to_string();
    assert!(said.contains(": 6 runs"), "{said}");
    // Submitting again while they are queued or running submits nothing.
    let again = sweep(&cluster, &plan_path, &["--slurm"]);
    assert!(
        text(&again).contains("nothing to submit"),
        "{}",
        text(&again)
    );

    // Task 0 is preempted (scontrol requeue: SIGTERM) and task 1 gets the time-limit
    // warning (USR1: the task requeues itself), both mid-run.
    let names = std::fs::read_to_string(out.join(format!("slurm/{job}.runs"))).expect("runs");
    let names: Vec<&str> = names.lines().collect();
    assert_eq!(names.len(), 6, "{names:?}");
    let (a, b) = (out.join(names[0]), out.join(names[1]));
    wait_mid_run(&a);
    wait_mid_run(&b);
    let requeue = cluster.scontrol(&["requeue", &format!("{job}_0")]);
    assert!(requeue.status.success(), "{}", text(&requeue));
    // Slurm 22.05 delivers a signal to one task of an array that still has pending tasks
    // but answers "Job can not be altered now" and retries for minutes: give scancel two
    // seconds and check the effect (the task requeues itself) instead of its status.
    let scancel = find("scancel").expect("scancel");
    let warn = Command::new("timeout")
        .arg("2")
        .arg(scancel)
        .args(["--batch", "--signal=USR1", &format!("{job}_1")])
        .env("SLURM_CONF", &cluster.conf)
        .output()
        .expect("timeout scancel");
    eprintln!("scancel --signal=USR1: {}", text(&warn).trim());
    restart_now(&cluster, &format!("{job}_0"), &a);
    restart_now(&cluster, &format!("{job}_1"), &b);

    // Meanwhile the status shows the runs' states (a run may have finished already).
    let status = text(&sweep(&cluster, &plan_path, &["--status"]));
    assert!(status.contains("with squeue's view"), "{status}");
    assert!(
        status.contains("running ") || status.contains("queued "),
        "{status}"
    );

    wait_for_empty_queue(&cluster, Duration::from_secs(600));
    eprintln!("array done after {:.1} s", t_start.elapsed().as_secs_f64());
    for (dir, how) in [
        (&a, "interrupted at step"),
        (&b, "requeued before the time limit"),
    ] {
        let log = std::fs::read_to_string(dir.join("slurm.log")).expect("slurm.log");
        assert!(log.contains(how), "{}: {log}", dir.display());
        assert!(log.contains("restart 1"), "{}: {log}", dir.display());
        assert!(
            log.contains("interrupted at step"),
            "{}: {log}",
            dir.display()
        );
    }

    // The status: every run done but the broken one, which failed with its error line.
    let status = sweep(&cluster, &plan_path, &["--status"]);
    let said = text(&status);
    assert!(status.status.success(), "{said}");
    assert!(said.contains("5 done, 1 failed"), "{said}");
    let failed = said
        .lines()
        .find(|l| l.starts_with("failed "))
        .expect("a failed line");
    assert!(
        failed.contains(BROKEN) && failed.contains("exit 1") && failed.contains("test_episodes"),
        "{failed}"
    );

    // The same plan on the local workers: the same bytes in every run.
    let local_plan = root.join("local.toml");
    std::fs::write(&local_plan, plan(&local_out, true)).expect("plan");
    let local = sweep(&cluster, &local_plan, &["--workers", "2"]);
    assert!(!local.status.success(), "the broken run fails locally too");
    let runs: Vec<&str> = names.iter().copied().filter(|n| *n != BROKEN).collect();
    assert_eq!(runs.len(), 5);
    for name in &runs {
        assert_same_run(&out.join(name), &local_out.join(name));
    }
    eprintln!(
        "local sweep done after {:.1} s",
        t_start.elapsed().as_secs_f64()
    );

    // Submitting again: only the failed run would go (as a local rerun retries it); the
    // plan without it submits nothing.
    let dry = text(&sweep(&cluster, &plan_path, &["--slurm", "--dry-run"]));
    assert!(
        dry.contains("would submit 1 runs (5 done or queued)"),
        "{dry}"
    );
    assert!(dry.contains(&format!("[0] {BROKEN}")), "{dry}");
    std::fs::write(&plan_path, plan(&out, false)).expect("plan");
    let last = sweep(&cluster, &plan_path, &["--slurm"]);
    assert!(
        last.status.success() && text(&last).contains("nothing to submit"),
        "{}",
        text(&last)
    );
    assert!(cluster.queue().trim().is_empty(), "{}", cluster.queue());

    // `risc report` reads the Slurm sweep directory.
    let report = risc(&cluster)
        .arg("report")
        .arg(&out)
        .arg("--out")
        .arg(root.join("report"))
        .output()
        .expect("report");
    assert!(report.status.success(), "{}", text(&report));
    drop(cluster);
    eprintln!("finished after {:.1} s", t_start.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&root);
}
