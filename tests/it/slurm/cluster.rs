//! A private single-node Slurm cluster for one test: munged, slurmctld and slurmd started as
//! this process's children, with their own munge key and socket, state and spool folders, logs
//! and a `slurm.conf` generated for this host, all under one temporary folder. [`Cluster`]'s
//! `Drop` cancels every job, stops the daemons by PID (SIGTERM, then SIGKILL), and kills by PID
//! whatever process still carries the cluster's marker in its environment (job steps that
//! outlived slurmd), also when the test fails or panics.

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The environment variable that marks every process this cluster starts (daemons, clients,
/// job steps, which inherit it), set to the cluster's folder.
pub const MARKER: &str = "PANTOSWEEP_TEST_SLURM_CLUSTER";

/// The programs a cluster needs, found on PATH or in /usr/sbin.
#[derive(Debug, Clone)]
pub struct Tools {
    pub munged: PathBuf,
    pub slurmctld: PathBuf,
    pub slurmd: PathBuf,
}

/// `name` on PATH, in /usr/sbin or in /usr/bin.
pub fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain([PathBuf::from("/usr/sbin"), PathBuf::from("/usr/bin")])
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// The daemons and client commands, root, and python3 with pyarrow; `Err` names what is missing.
pub fn find_tools() -> Result<Tools, String> {
    let mut missing = Vec::new();
    let mut get = |name: &str| {
        let p = which(name);
        if p.is_none() {
            missing.push(name.to_string());
        }
        p.unwrap_or_default()
    };
    let tools = Tools {
        munged: get("munged"),
        slurmctld: get("slurmctld"),
        slurmd: get("slurmd"),
    };
    for client in ["sbatch", "squeue", "scontrol", "scancel", "sinfo"] {
        get(client);
    }
    if !missing.is_empty() {
        return Err(format!("not found: {}", missing.join(", ")));
    }
    let uid = Command::new("id")
        .arg("-u")
        .output()
        .map_err(|e| e.to_string())?;
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        return Err("not root (the test runs slurmd and its jobs as root)".into());
    }
    let py = Command::new("python3")
        .args(["-c", "import pyarrow"])
        .output()
        .map_err(|e| format!("python3: {e}"))?;
    if !py.status.success() {
        return Err("python3 cannot import pyarrow (pip install pyarrow)".into());
    }
    Ok(tools)
}

/// A running single-node cluster (see the module docs).
pub struct Cluster {
    /// Holds everything; removed last, on drop.
    pub dir: tempfile::TempDir,
    /// The generated `slurm.conf`; client commands get it as `SLURM_CONF`.
    pub conf: PathBuf,
    /// The node's name (`slurmd -C`, the host's short name).
    pub node: String,
    /// Daemons in start order.
    children: Vec<(&'static str, Child)>,
}

/// Two distinct free TCP ports on 127.0.0.1 (both bound at once, then released).
fn free_ports() -> (u16, u16) {
    let bind = || TcpListener::bind("127.0.0.1:0").expect("a free TCP port on 127.0.0.1");
    let (a, b) = (bind(), bind());
    let port = |l: &TcpListener| l.local_addr().expect("a bound address").port();
    (port(&a), port(&b))
}

fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> bool) -> Result<(), String> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if ready() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Err(format!("{what}: not ready after {timeout:?}"))
}

/// The node line of `slurmd -C` (CPUs, sockets, cores, threads, RealMemory as slurmd will
/// report them when it registers), with the address set to 127.0.0.1.
fn node_line(slurmd: &Path) -> Result<(String, String), String> {
    let out = Command::new(slurmd)
        .arg("-C")
        .output()
        .map_err(|e| format!("slurmd -C: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("NodeName="))
        .ok_or_else(|| format!("slurmd -C printed no NodeName line: {text}"))?;
    let node = line["NodeName=".len()..]
        .split_whitespace()
        .next()
        .unwrap_or_default()
        .to_string();
    Ok((node, format!("{line} NodeAddr=127.0.0.1 State=UNKNOWN")))
}

impl Cluster {
    /// Starts munged, slurmctld and slurmd and waits until the node is idle.
    pub fn start(tools: &Tools) -> Result<Cluster, String> {
        let dir = tempfile::Builder::new()
            .prefix("pantosweep-slurm-")
            .tempdir()
            .map_err(|e| e.to_string())?;
        let (node, node_line) = node_line(&tools.slurmd)?;
        let mut cluster = Cluster {
            conf: dir.path().join("slurm.conf"),
            dir,
            node,
            children: Vec::new(),
        };
        let d = cluster.dir.path().to_path_buf();
        for sub in ["munge", "run", "state", "spool", "log"] {
            std::fs::create_dir_all(d.join(sub)).map_err(|e| e.to_string())?;
        }
        set_mode(&d.join("munge"), 0o700)?;
        set_mode(&d.join("run"), 0o755)?;
        let key = d.join("munge/munge.key");
        let mut bytes = vec![0u8; 1024];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .map_err(|e| format!("/dev/urandom: {e}"))?;
        std::fs::write(&key, &bytes).map_err(|e| e.to_string())?;
        set_mode(&key, 0o400)?;
        let socket = d.join("run/munge.socket");

        let mut munged = Command::new(&tools.munged);
        munged
            .arg("--foreground")
            .arg("--force")
            .arg(format!("--key-file={}", key.display()))
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--pid-file={}", d.join("run/munged.pid").display()))
            .arg(format!("--seed-file={}", d.join("munge/seed").display()))
            .arg(format!("--log-file={}", d.join("log/munged.log").display()));
        cluster.spawn("munged", munged)?;
        wait_for("munged's socket", Duration::from_secs(10), || {
            socket.exists()
        })?;

        std::fs::write(
            &cluster.conf,
            slurm_conf(&d, &cluster.node, &node_line, &socket),
        )
        .map_err(|e| e.to_string())?;
        let mut ctld = Command::new(&tools.slurmctld);
        ctld.arg("-D").arg("-f").arg(&cluster.conf);
        cluster.spawn("slurmctld", ctld)?;
        let mut slurmd = Command::new(&tools.slurmd);
        slurmd.arg("-D").arg("-f").arg(&cluster.conf);
        cluster.spawn("slurmd", slurmd)?;

        let idle = wait_for("the node", Duration::from_secs(30), || {
            cluster
                .client("sinfo", &["-h", "-N", "-o", "%T"])
                .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
                .unwrap_or(false)
        });
        if let Err(e) = idle {
            return Err(format!("{e}\n{}", cluster.diagnostics()));
        }
        Ok(cluster)
    }

    fn spawn(&mut self, name: &'static str, mut cmd: Command) -> Result<(), String> {
        let log = |suffix: &str| {
            std::fs::File::create(self.dir.path().join(format!("log/{name}.{suffix}")))
                .map(Stdio::from)
                .map_err(|e| e.to_string())
        };
        cmd.env("SLURM_CONF", &self.conf)
            .env(MARKER, self.dir.path())
            .stdin(Stdio::null())
            .stdout(log("out")?)
            .stderr(log("err")?);
        let child = cmd.spawn().map_err(|e| format!("{name}: {e}"))?;
        self.children.push((name, child));
        Ok(())
    }

    /// A command that talks to this cluster (`SLURM_CONF`, the marker).
    pub fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf).env(MARKER, self.dir.path());
        c
    }

    /// Runs a client command (`squeue`, `scontrol`, …) to completion.
    pub fn client(&self, program: &str, args: &[&str]) -> std::io::Result<Output> {
        let path = which(program).unwrap_or_else(|| PathBuf::from(program));
        self.command(path).args(args).stdin(Stdio::null()).output()
    }

    /// `scontrol show job -o ID`: one `key=value …` line per job (per array task).
    pub fn jobs(&self, id: &str) -> Vec<String> {
        self.client("scontrol", &["show", "job", "-o", id])
            .map(|o| {
                String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .filter(|l| l.starts_with("JobId="))
                    .map(str::to_string)
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The queue, the jobs' records and the daemons' log tails, for a failure message.
    pub fn diagnostics(&self) -> String {
        let mut s = String::new();
        for (prog, args) in [
            ("sinfo", vec!["-N", "-l"]),
            ("squeue", vec!["-l"]),
            ("scontrol", vec!["show", "job"]),
        ] {
            if let Ok(o) = self.client(prog, &args) {
                s += &format!(
                    "--- {prog} {}\n{}{}",
                    args.join(" "),
                    String::from_utf8_lossy(&o.stdout),
                    String::from_utf8_lossy(&o.stderr)
                );
            }
        }
        for log in [
            "slurmctld.log",
            "slurmd.log",
            "munged.log",
            "slurmctld.err",
            "slurmd.err",
        ] {
            let text =
                std::fs::read_to_string(self.dir.path().join("log").join(log)).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            let tail = &lines[lines.len().saturating_sub(25)..];
            s += &format!("--- tail of {log}\n{}\n", tail.join("\n"));
        }
        s
    }

    /// Cancels every job and waits (up to 20 s) for the queue to drain, so that no job step
    /// outlives slurmd.
    fn cancel_all(&self) {
        let _ = self.client("scancel", &["--user=root"]);
        let _ = wait_for("the queue to drain", Duration::from_secs(20), || {
            self.client("squeue", &["-h", "-o", "%i"])
                .map(|o| o.status.success() && o.stdout.iter().all(u8::is_ascii_whitespace))
                .unwrap_or(true)
        });
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        self.cancel_all();
        while let Some((name, mut child)) = self.children.pop() {
            stop(name, &mut child);
        }
        for pid in marked_processes(self.dir.path()) {
            eprintln!("slurm cluster: killing leftover process {pid}");
            let _ = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
        }
    }
}

/// SIGTERM, up to 10 s to exit, then SIGKILL; always reaped.
fn stop(name: &str, child: &mut Child) {
    if matches!(child.try_wait(), Ok(Some(_))) {
        return;
    }
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        if matches!(child.try_wait(), Ok(Some(_))) {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!("slurm cluster: {name} ignored SIGTERM for 10 s: killing it");
    let _ = child.kill();
    let _ = child.wait();
}

/// PIDs of live processes whose environment has `MARKER=dir` (the daemons' and jobs'
/// descendants), this process excluded.
pub fn marked_processes(dir: &Path) -> Vec<u32> {
    let needle = format!("{MARKER}={}", dir.display()).into_bytes();
    let me = std::process::id();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut pids = Vec::new();
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if pid == me {
            continue;
        }
        let Ok(env) = std::fs::read(e.path().join("environ")) else {
            continue;
        };
        let zombie = std::fs::read_to_string(e.path().join("stat"))
            .map(|s| {
                s.rsplit(')')
                    .next()
                    .unwrap_or("")
                    .trim_start()
                    .starts_with('Z')
            })
            .unwrap_or(false);
        if !zombie && env.split(|&b| b == 0).any(|v| v == needle.as_slice()) {
            pids.push(pid);
        }
    }
    pids
}

fn set_mode(path: &Path, mode: u32) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The cluster's `slurm.conf`: one node (as `slurmd -C` describes this host), one partition,
/// no accounting, no cgroups; ports chosen free; everything under `d`.
fn slurm_conf(d: &Path, node: &str, node_line: &str, socket: &Path) -> String {
    let p = |sub: &str| d.join(sub).display().to_string();
    let (ctld_port, slurmd_port) = free_ports();
    format!(
        "# Generated by tests/it/slurm.rs for one test run.
ClusterName=pantosweep-test
SlurmctldHost={node}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire is also how long a requeued job waits before it may start again (default 120 s).
AuthInfo=socket={socket},cred_expire=5
StateSaveLocation={state}
SlurmdSpoolDir={spool}
SlurmctldPidFile={ctld_pid}
SlurmdPidFile={slurmd_pid}
SlurmctldLogFile={ctld_log}
SlurmdLogFile={slurmd_log}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
# Finished jobs stay visible to `scontrol show job` for 10 minutes.
MinJobAge=600
KillWait=5
# Pending jobs (a requeued task past its hold, a merge whose dependency is settled) are
# reconsidered every second, not every 60 s (main loop) / 30 s (backfill).
SchedulerParameters=sched_interval=1,bf_interval=1
{node_line}
PartitionName=test Nodes={node} Default=YES MaxTime=INFINITE State=UP
",
        socket = socket.display(),
        state = p("state"),
        spool = p("spool"),
        ctld_pid = p("run/slurmctld.pid"),
        slurmd_pid = p("run/slurmd.pid"),
        ctld_log = p("log/slurmctld.log"),
        slurmd_log = p("log/slurmd.log"),
    )
}
