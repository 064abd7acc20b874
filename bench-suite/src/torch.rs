//! PyTorch's DDPG update, the speed suite's reference: `python/ddpg_update.py --serve` in a
//! process of its own per setting, kept running so that its repeats interleave with the
//! backends' (one command per repeat: `BATCH N`, answered by the seconds of N updates).

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use anyhow::{Context, Result, bail};

use crate::updates::Timed;

/// The settings the suite measures (`--mode` of the script): the loop as most code writes
/// it, and with fused AdamW and foreach soft updates. `compile` (`best` under torch.compile)
/// exists in the script and was slower than `best` on this VM's CPU
/// (`bench-suite/reports/README.md` says by how much), so the suite leaves it out.
pub const MODES: [&str; 2] = ["plain", "best"];

/// The python of the PyTorch virtualenv: `$HGB_TORCH_PYTHON`, else
/// `${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}/bin/python`, if it exists.
pub fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HGB_TORCH_PYTHON") {
        return Some(PathBuf::from(p)).filter(|p| p.is_file());
    }
    let venv = std::env::var_os("HGB_TORCH_VENV")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/hgb/torch-venv"))
        })?;
    Some(venv.join("bin/python")).filter(|p| p.is_file())
}

/// The PyTorch script, embedded so that the binary runs it from anywhere.
const SCRIPT: &str = include_str!("../python/ddpg_update.py");

/// One setting's running script.
pub struct TorchUpdates {
    pub mode: &'static str,
    pub version: String,
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    /// The warm-up's seconds at each batch built so far (its compilation, with `compile`).
    pub warmup_seconds: Vec<(usize, f64)>,
}

/// Starts the script with `python` once per setting of [`MODES`], one thread each, each
/// batch size warmed up with `warmup` updates. The script is written into `dir` and removed
/// once every process has read it.
pub fn start(python: &Path, dir: &Path, warmup: usize) -> Result<Vec<TorchUpdates>> {
    let script = dir.join("ddpg_update.py");
    std::fs::write(&script, SCRIPT).with_context(|| format!("writing {}", script.display()))?;
    let started = MODES
        .iter()
        .map(|&mode| TorchUpdates::start(python, &script, mode, warmup))
        .collect();
    std::fs::remove_file(&script).ok();
    started
}

impl TorchUpdates {
    fn start(python: &Path, script: &Path, mode: &'static str, warmup: usize) -> Result<Self> {
        let mut child = Command::new(python)
            .arg(script)
            .args(["--serve", "--mode", mode, "--warmup", &warmup.to_string()])
            .env("OMP_NUM_THREADS", "1")
            .env("MKL_NUM_THREADS", "1")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .with_context(|| format!("running {} {}", python.display(), script.display()))?;
        let stdin = child.stdin.take().context("the script's stdin")?;
        let stdout = BufReader::new(child.stdout.take().context("the script's stdout")?);
        let mut t = TorchUpdates {
            mode,
            version: String::new(),
            child,
            stdin,
            stdout,
            warmup_seconds: Vec::new(),
        };
        // its first line comes once torch is imported: the script has been read
        let hello = t.reply()?;
        t.version = hello["torch"]
            .as_str()
            .context("the script did not say its torch version")?
            .to_string();
        Ok(t)
    }

    /// The script's next line, as JSON; its exit status when there is none (its error went
    /// to the suite's stderr).
    fn reply(&mut self) -> Result<serde_json::Value> {
        let mut line = String::new();
        if self.stdout.read_line(&mut line)? == 0 {
            let status = self.child.wait()?;
            bail!(
                "the PyTorch script (--mode {}) stopped: {status}",
                self.mode
            );
        }
        serde_json::from_str(&line).with_context(|| format!("the PyTorch script printed {line:?}"))
    }

    fn command(&mut self, batch: usize, n: usize) -> Result<serde_json::Value> {
        writeln!(self.stdin, "{batch} {n}")?;
        self.stdin.flush()?;
        self.reply()
    }
}

impl Timed for TorchUpdates {
    fn prepare(&mut self, batch: usize) -> Result<()> {
        let v = self.command(batch, 0)?;
        let warmup = v["compile_seconds"]
            .as_f64()
            .context("no compile_seconds")?;
        self.warmup_seconds.push((batch, warmup));
        Ok(())
    }

    fn seconds(&mut self, batch: usize, n: usize) -> Result<f64> {
        self.command(batch, n)?["seconds"]
            .as_f64()
            .context("no seconds from the PyTorch script")
    }
}

impl Drop for TorchUpdates {
    fn drop(&mut self) {
        self.child.kill().ok();
        self.child.wait().ok();
    }
}
