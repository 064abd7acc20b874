//! The files a run writes: `config.toml`, `episodes.csv`, `graph.json`,
//! `actor.safetensors`, `critic.safetensors`, `summary.json`, TensorBoard's
//! `events.out.tfevents.*` ([`crate::run::tensorboard`]) and, with hand edits, `edits.jsonl`.
//! Whole files are written atomically (a temporary file in the same directory, synced, then
//! renamed), so a reader never sees half a file; `episodes.csv` and the event file grow a
//! row, flushed, per episode.
//!
//! The commands that look at a finished run (`hgb eval`, `hgb render`, `hgb view`) read its
//! files back with [`read_file`], [`read_config`] and [`read_env`].

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::picture::env::EnvPicture;
use hgb_core::edits::Edit;
use hgb_core::env::{EnvSpec, GoalEnv};
use hgb_core::experiment::{EpisodeRecord, EvalRecord};
use hgb_envs::PointEnv;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::run::config::RunConfig;
use crate::run::tensorboard::EventFile;

/// The bytes of the file `name` of the run directory `dir`; a missing or unreadable one is
/// an I/O error naming its path, with the OS's reason as its source.
pub fn read_file(dir: &Path, name: &str) -> Result<Vec<u8>> {
    let path = dir.join(name);
    std::fs::read(&path).map_err(Error::io(path))
}

/// The run's resolved config, read from its `config.toml` and validated.
pub fn read_config(dir: &Path) -> Result<RunConfig> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(Error::io(path))?;
    let config = RunConfig::from_toml(&text, &[])?;
    config.validate()?;
    Ok(config)
}

/// The run's config ([`read_config`]) and the env it trained on.
pub fn read_env(dir: &Path) -> Result<(RunConfig, PointEnv)> {
    let config = read_config(dir)?;
    let env = PointEnv::new(config.run.env_config()?)?;
    Ok((config, env))
}

/// The run's config ([`read_config`]) and the picture of the env it trained on: a PointEnv's,
/// a Gymnasium maze's, or a Gymnasium env's goal space.
pub fn read_picture(dir: &Path) -> Result<(RunConfig, EnvPicture)> {
    let config = read_config(dir)?;
    let picture = picture_of(&config)?;
    Ok((config, picture))
}

/// The picture of the env a run of `config` trains on: a PointEnv's, a Gymnasium maze's, or
/// a Gymnasium env's goal space.
pub fn picture_of(config: &RunConfig) -> Result<EnvPicture> {
    Ok(match &config.run.gym {
        Some(gym) => match &gym.maze {
            Some(maze) => EnvPicture::of_maze(&gym.id, maze),
            None => EnvPicture::goal_space(&gym.id),
        },
        None => EnvPicture::of(&PointEnv::new(config.run.env_config()?)?),
    })
}

/// The sizes of the env a run of `config` trains on.
pub fn spec_of(config: &RunConfig) -> Result<EnvSpec> {
    Ok(match &config.run.gym {
        Some(gym) => gym.spec(),
        None => PointEnv::new(config.run.env_config()?)?.spec(),
    })
}

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename, fsync of the directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |f| f.write_all(bytes))
}

/// Writes to `path` atomically what `write` writes into a temporary file beside it; if
/// `write` or the sync fails, the temporary file is removed and `path` keeps its old content.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut File) -> std::io::Result<()>,
) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(Error::io(dir))?;
    write(tmp.as_file_mut()).map_err(Error::io(path))?;
    tmp.as_file().sync_all().map_err(Error::io(path))?;
    tmp.persist(path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e.error,
    })?;
    // The rename itself is durable once the directory is synced.
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(Error::io(dir))
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text =
        serde_json::to_vec_pretty(value).map_err(Error::json_write(path.display().to_string()))?;
    write_atomic(path, &text)
}

/// The file of the hand edits a run applied, one JSON line each ([`hgb_core::edits`]).
pub const EDITS: &str = "edits.jsonl";

/// The edits of an edits file, refusing one that does not parse (naming the file and line).
pub fn read_edits(path: &Path) -> Result<Vec<Edit>> {
    let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
    hgb_core::edits::parse_jsonl(&text).map_err(|source| Error::EditsFile {
        path: path.to_path_buf(),
        source,
    })
}

/// The rows of the run's `episodes.csv`; none when it has no such file.
pub fn read_episodes(dir: &Path) -> Result<Vec<EpisodeRecord>> {
    let path = dir.join("episodes.csv");
    if !path.exists() {
        return Ok(Vec::new());
    }
    csv::Reader::from_path(&path)
        .and_then(|mut r| r.deserialize().collect::<std::result::Result<Vec<_>, _>>())
        .map_err(|e| csv_error(&path, e))
}

/// An open run directory.
pub struct RunDir {
    path: PathBuf,
    episodes: csv::Writer<File>,
    events: EventFile,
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
            episodes: rows_writer(file, &csv_path)?,
            events: EventFile::create(path)?,
        })
    }

    /// Opens an existing run directory to continue it after `records`, the episodes of the
    /// checkpoint it resumes from: `episodes.csv` and the event file are replaced
    /// (atomically) with those episodes, dropping any written after the checkpoint, then
    /// appended to.
    pub fn resume(path: &Path, records: &[EpisodeRecord]) -> Result<Self> {
        let csv_path = path.join("episodes.csv");
        let mut text = rows_writer(Vec::new(), &csv_path)?;
        for r in records {
            text.serialize(r).map_err(|e| csv_error(&csv_path, e))?;
        }
        let bytes = text.into_inner().map_err(|e| Error::Io {
            path: csv_path.clone(),
            source: e.into_error(),
        })?;
        write_atomic(&csv_path, &bytes)?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(Error::io(&csv_path))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            episodes: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(file),
            events: EventFile::resume(path, records)?,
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

    /// Appends `edits` to `edits.jsonl` (made when missing) in one write, synced.
    pub fn append_edits(&self, edits: &[Edit]) -> Result<()> {
        if edits.is_empty() {
            return Ok(());
        }
        let path = self.path.join(EDITS);
        let text = hgb_core::edits::to_jsonl(edits)?;
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(Error::io(&path))?;
        file.write_all(text.as_bytes())
            .and_then(|()| file.sync_data())
            .map_err(Error::io(path))
    }

    /// Appends one row to `episodes.csv` and one event to the event file, each flushed.
    pub fn append_episode(&mut self, record: &EpisodeRecord) -> Result<()> {
        let path = self.path.join("episodes.csv");
        self.episodes
            .serialize(record)
            .map_err(|e| csv_error(&path, e))?;
        self.episodes.flush().map_err(Error::io(path))?;
        self.events.append(record)
    }
}

impl RunDir {
    /// Writes `evals.csv` whole (a row an evaluation), atomically: rewritten from the run's
    /// records, it holds after a resume exactly the evaluations of the checkpoint and after.
    pub fn write_evals(&self, evals: &[EvalRecord]) -> Result<()> {
        let path = self.path.join(EVALS);
        let mut w = csv::Writer::from_writer(Vec::new());
        for e in evals {
            w.serialize(e).map_err(|e| csv_error(&path, e))?;
        }
        let bytes = w.into_inner().map_err(|e| Error::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        write_atomic(&path, &bytes)
    }
}

/// The evaluations' file of a run directory (`experiment.eval_every_steps`).
pub const EVALS: &str = "evals.csv";

/// The columns of `episodes.csv`, in the order of [`EpisodeRecord`]'s fields.
pub const EPISODE_COLUMNS: [&str; 9] = [
    "episode",
    "success",
    "return",
    "steps",
    "graph_nodes",
    "graph_edges",
    "wall_seconds",
    "critic_loss",
    "actor_loss",
];

/// A CSV writer for episode rows into `w`, the header already written.
fn rows_writer<W: Write>(w: W, path: &Path) -> Result<csv::Writer<W>> {
    let mut writer = csv::WriterBuilder::new().has_headers(false).from_writer(w);
    writer
        .write_record(EPISODE_COLUMNS)
        .map_err(|e| csv_error(path, e))?;
    Ok(writer)
}

/// A CSV error on `path`, as an I/O error naming it.
pub(crate) fn csv_error(path: &Path, e: csv::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_that_fails_midway_leaves_the_old_file_and_no_debris() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("checkpoint.safetensors");
        write_atomic(&path, b"the good checkpoint").unwrap();
        let err = write_atomic_with(&path, |f| {
            f.write_all(b"half of a new one")?;
            Err(std::io::Error::other("injected: disk full"))
        })
        .unwrap_err();
        let err = format!("{:#}", anyhow::Error::new(err));
        assert!(
            err.contains("checkpoint.safetensors") && err.contains("injected"),
            "{err}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"the good checkpoint");
        let files: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
        assert_eq!(files.len(), 1, "a temporary file was left behind");
        write_atomic(&path, b"the next one").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"the next one");
    }

    #[test]
    fn the_episode_rows_read_back_as_written_empty_losses_included() {
        let tmp = tempfile::tempdir().unwrap();
        assert!(read_episodes(tmp.path()).unwrap().is_empty());
        let row = |episode, critic_loss| EpisodeRecord {
            episode,
            success: 1,
            ret: -7.0,
            steps: 7,
            graph_nodes: 12,
            graph_edges: 30,
            wall_seconds: 0.125,
            critic_loss,
            actor_loss: critic_loss.map(|l| -l),
        };
        let rows = vec![row(0, None), row(1, Some(0.5))];
        let mut dir = RunDir::create(tmp.path(), false).unwrap();
        for r in &rows {
            dir.append_episode(r).unwrap();
        }
        assert_eq!(read_episodes(tmp.path()).unwrap(), rows);
    }
}
