//! The files a run writes: `config.toml`, `episodes.csv`, `graph.json`,
//! `actor.safetensors`, `critic.safetensors` and `summary.json`. Whole files are written
//! atomically (a temporary file in the same directory, synced, then renamed), so a reader
//! never sees half a file; `episodes.csv` grows a row, flushed, per episode.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use hgb_core::experiment::EpisodeRecord;
use serde::Serialize;

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(Error::io(dir))?;
    tmp.write_all(bytes).map_err(Error::io(path))?;
    tmp.as_file().sync_all().map_err(Error::io(path))?;
    tmp.persist(path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e.error,
    })?;
    Ok(())
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_vec_pretty(value).map_err(|e| Error::Config(e.to_string()))?;
    write_atomic(path, &text)
}

/// An open run directory.
pub struct RunDir {
    path: PathBuf,
    episodes: csv::Writer<File>,
}

impl RunDir {
    /// Creates the directory (and its parents). An existing non-empty directory is refused
    /// unless `force`.
    pub fn create(path: &Path, force: bool) -> Result<Self> {
        let non_empty = path.read_dir().is_ok_and(|mut d| d.next().is_some());
        if non_empty && !force {
            return Err(Error::OutputExists(path.to_path_buf()));
        }
        std::fs::create_dir_all(path).map_err(Error::io(path))?;
        let csv_path = path.join("episodes.csv");
        let file = File::create(&csv_path).map_err(Error::io(&csv_path))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            episodes: csv::Writer::from_writer(file),
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes a whole file of the run atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        write_atomic(&self.path.join(name), bytes)
    }

    /// Writes a JSON file of the run atomically.
    pub fn write_json(&self, name: &str, value: &impl Serialize) -> Result<()> {
        write_json(&self.path.join(name), value)
    }

    /// Appends one row to `episodes.csv` and flushes it.
    pub fn append_episode(&mut self, record: &EpisodeRecord) -> Result<()> {
        let path = self.path.join("episodes.csv");
        self.episodes.serialize(record).map_err(|e| Error::Io {
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        self.episodes.flush().map_err(Error::io(path))
    }
}
