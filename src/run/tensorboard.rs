//! TensorBoard's event file for a run: the per-episode scalars, so that
//! `tensorboard --logdir runs` compares runs and backends.
//!
//! The file is `events.out.tfevents.<unix seconds>.<host>` in the run directory: TFRecord
//! framing (a little-endian `u64` length, its masked CRC-32C, the bytes, their masked
//! CRC-32C) around protobuf `Event` messages, encoded with prost from the three message
//! types of TensorFlow's `event.proto` and `summary.proto` that scalars need. The first
//! event holds the file version, as TensorBoard's own writers put it; then one event per
//! episode, its step the episode index and its wall time the run's start plus the episode's
//! `wall_seconds`. The file is a function of the run's start and its episode records, so a
//! resumed run rewrites it from the records it kept, as it does `episodes.csv`.
//!
//! No crate was taken for the format: `tensorboard-rs` (last release 2022) is marked
//! inactive by its author, and `tfrecord` pulls in far more than scalars need.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use hgb_core::experiment::EpisodeRecord;
use prost::Message;

use crate::error::{Error, Result};
use crate::run::dir::write_atomic;

/// The start of every event file's name; TensorBoard finds files by it.
pub const PREFIX: &str = "events.out.tfevents.";

/// The file version TensorBoard's readers expect in the first event.
const FILE_VERSION: &str = "brain.Event:2";

/// `tensorflow.Event`, with the fields a scalar log uses.
#[derive(Clone, PartialEq, Message)]
struct Event {
    #[prost(double, tag = "1")]
    wall_time: f64,
    #[prost(int64, tag = "2")]
    step: i64,
    #[prost(oneof = "What", tags = "3, 5")]
    what: Option<What>,
}

#[derive(Clone, PartialEq, prost::Oneof)]
enum What {
    #[prost(string, tag = "3")]
    FileVersion(String),
    #[prost(message, tag = "5")]
    Summary(Summary),
}

/// `tensorflow.Summary`.
#[derive(Clone, PartialEq, Message)]
struct Summary {
    #[prost(message, repeated, tag = "1")]
    value: Vec<Value>,
}

/// `tensorflow.Summary.Value`, a scalar (`simple_value`, the one member of its `value`
/// oneof written here).
#[derive(Clone, PartialEq, Message)]
struct Value {
    #[prost(string, tag = "1")]
    tag: String,
    #[prost(float, optional, tag = "2")]
    simple_value: Option<f32>,
}

/// One scalar of an event file, as [`read`] gives it back.
#[derive(Debug, Clone, PartialEq)]
pub struct Scalar {
    pub step: i64,
    pub wall_time: f64,
    pub tag: String,
    pub value: f32,
}

/// The scalars an episode logs, by tag: its outcome, the mean losses of the updates after
/// it (when any ran) and the graph's size.
fn scalars(r: &EpisodeRecord) -> Vec<(&'static str, f32)> {
    let mut s = vec![
        ("episode/success", f32::from(r.success)),
        ("episode/return", r.ret),
        ("episode/steps", r.steps as f32),
        ("graph/nodes", r.graph_nodes as f32),
        ("graph/edges", r.graph_edges as f32),
    ];
    s.extend(r.critic_loss.map(|l| ("loss/critic", l)));
    s.extend(r.actor_loss.map(|l| ("loss/actor", l)));
    s
}

/// A run's open event file, appended to per episode.
#[derive(Debug)]
pub struct EventFile {
    path: PathBuf,
    file: File,
    /// The run's start, in Unix seconds: the first event's wall time.
    start: f64,
}

impl EventFile {
    /// A new event file in `dir`, holding the file version; any event files already there
    /// (a run overwritten with `--force`) are removed first.
    pub fn create(dir: &Path) -> Result<Self> {
        for old in find(dir)? {
            std::fs::remove_file(&old).map_err(Error::io(old))?;
        }
        let start = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let host = gethostname::gethostname();
        let name = format!("{PREFIX}{}.{}", start as u64, host.to_string_lossy());
        let path = dir.join(name);
        write_atomic(&path, &header(start))?;
        Self::append_to(path, start)
    }

    /// The event file of the run in `dir` rewritten to hold `records` and nothing after
    /// them, for a run that continues from its checkpoint; a run without one (written before
    /// hgb logged for TensorBoard) gets a new one.
    pub fn resume(dir: &Path, records: &[EpisodeRecord]) -> Result<Self> {
        let Some(path) = find(dir)?.pop() else {
            let mut events = Self::create(dir)?;
            for r in records {
                events.append(r)?;
            }
            return Ok(events);
        };
        let start = read_start(&path)?;
        let mut bytes = header(start);
        for r in records {
            bytes.extend(episode_record(start, r));
        }
        write_atomic(&path, &bytes)?;
        Self::append_to(path, start)
    }

    fn append_to(path: PathBuf, start: f64) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(Error::io(&path))?;
        Ok(EventFile { path, file, start })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends the episode's scalars as one event, flushed to the OS.
    pub fn append(&mut self, record: &EpisodeRecord) -> Result<()> {
        self.file
            .write_all(&episode_record(self.start, record))
            .and_then(|()| self.file.flush())
            .map_err(Error::io(&self.path))
    }
}

/// The event files in `dir`, by name (so by creation time).
pub fn find(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(Error::io(dir))? {
        let entry = entry.map_err(Error::io(dir))?;
        if entry.file_name().to_string_lossy().starts_with(PREFIX) {
            found.push(entry.path());
        }
    }
    found.sort();
    Ok(found)
}

/// The first record of every event file: the file version, at the run's start.
fn header(start: f64) -> Vec<u8> {
    let event = Event {
        wall_time: start,
        step: 0,
        what: Some(What::FileVersion(FILE_VERSION.into())),
    };
    frame(&event.encode_to_vec())
}

/// The framed event of one episode.
fn episode_record(start: f64, r: &EpisodeRecord) -> Vec<u8> {
    let value = scalars(r)
        .into_iter()
        .map(|(tag, v)| Value {
            tag: tag.into(),
            simple_value: Some(v),
        })
        .collect();
    let event = Event {
        wall_time: start + r.wall_seconds,
        step: r.episode as i64,
        what: Some(What::Summary(Summary { value })),
    };
    frame(&event.encode_to_vec())
}

/// TFRecord's checksum: CRC-32C, rotated and offset so that a CRC over data holding CRCs
/// stays strong.
fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// `data` framed as one TFRecord.
fn frame(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

/// The events of the file at `path`, every checksum checked.
fn read_events(path: &Path) -> Result<Vec<Event>> {
    let bytes = std::fs::read(path).map_err(Error::io(path))?;
    let corrupt = |reason: String| Error::EventFile {
        path: path.to_path_buf(),
        reason,
    };
    let mut events = Vec::new();
    let mut rest = &bytes[..];
    while !rest.is_empty() {
        let at = bytes.len() - rest.len();
        let (len, crc) = match (rest.get(..8), rest.get(8..12)) {
            (Some(len), Some(crc)) => (len, crc),
            _ => return Err(corrupt(format!("a record cut short at byte {at}"))),
        };
        if masked_crc(len) != u32::from_le_bytes(crc.try_into().expect("4 bytes")) {
            return Err(corrupt(format!(
                "the length at byte {at} fails its checksum"
            )));
        }
        let n = u64::from_le_bytes(len.try_into().expect("8 bytes"));
        let data = usize::try_from(n)
            .ok()
            .and_then(|n| rest.get(12..12usize.checked_add(n)?.checked_add(4)?))
            .ok_or_else(|| corrupt(format!("a record cut short at byte {at}")))?;
        let (data, crc) = data.split_at(data.len() - 4);
        if masked_crc(data) != u32::from_le_bytes(crc.try_into().expect("4 bytes")) {
            return Err(corrupt(format!(
                "the record at byte {at} fails its checksum"
            )));
        }
        let event = Event::decode(data)
            .map_err(|e| corrupt(format!("the record at byte {at} is not an event: {e}")))?;
        events.push(event);
        rest = &rest[12 + data.len() + 4..];
    }
    Ok(events)
}

/// The run's start recorded in the event file at `path` (its first event's wall time).
fn read_start(path: &Path) -> Result<f64> {
    match read_events(path)?.first() {
        Some(Event {
            wall_time,
            what: Some(What::FileVersion(_)),
            ..
        }) => Ok(*wall_time),
        _ => Err(Error::EventFile {
            path: path.to_path_buf(),
            reason: "it does not start with the file version".into(),
        }),
    }
}

/// The scalars of the event file at `path`, in the order they were written.
pub fn read(path: &Path) -> Result<Vec<Scalar>> {
    let mut out = Vec::new();
    for event in read_events(path)? {
        if let Some(What::Summary(summary)) = event.what {
            for v in summary.value {
                out.extend(v.simple_value.map(|value| Scalar {
                    step: event.step,
                    wall_time: event.wall_time,
                    tag: v.tag,
                    value,
                }));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(episode: usize, losses: bool) -> EpisodeRecord {
        EpisodeRecord {
            episode,
            success: (episode % 2) as u8,
            ret: -(episode as f32),
            steps: 10 + episode,
            graph_nodes: 3,
            graph_edges: 5,
            wall_seconds: 0.5 * episode as f64,
            critic_loss: losses.then_some(0.25),
            actor_loss: losses.then_some(-1.5),
        }
    }

    /// The CRC-32C check value of the standard ("123456789" gives 0xE3069283) and the
    /// masking TFRecord defines, computed by hand: rotated right by 15 it is 0x2507C60D,
    /// plus 0xA282EAD8 (mod 2^32) 0xC78AB0E5.
    #[test]
    fn the_checksum_is_masked_crc32c() {
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(masked_crc(b"123456789"), 0xc78a_b0e5);
    }

    /// A record: the length as eight little-endian bytes, their masked CRC, the data, its
    /// masked CRC.
    #[test]
    fn a_record_is_length_crc_data_crc() {
        let r = frame(&[7, 8, 9]);
        assert_eq!(r.len(), 8 + 4 + 3 + 4);
        assert_eq!(&r[..8], &3u64.to_le_bytes());
        assert_eq!(&r[8..12], &masked_crc(&3u64.to_le_bytes()).to_le_bytes());
        assert_eq!(&r[12..15], &[7, 8, 9]);
        assert_eq!(&r[15..], &masked_crc(&[7, 8, 9]).to_le_bytes());
    }

    #[test]
    fn the_episodes_read_back_and_a_resume_drops_what_came_after_its_checkpoint() {
        let tmp = tempfile::tempdir().unwrap();
        let mut events = EventFile::create(tmp.path()).unwrap();
        let name = events
            .path()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(name.starts_with(PREFIX), "{name}");
        let records: Vec<_> = (0..4).map(|e| record(e, e > 0)).collect();
        for r in &records {
            events.append(r).unwrap();
        }
        let scalars = read(events.path()).unwrap();
        // five scalars a record, and the two losses once updates ran
        assert_eq!(scalars.len(), 5 + 3 * 7);
        let start = read_start(events.path()).unwrap();
        let success: Vec<_> = scalars
            .iter()
            .filter(|s| s.tag == "episode/success")
            .map(|s| (s.step, s.value, s.wall_time - start))
            .collect();
        assert_eq!(
            success,
            vec![(0, 0.0, 0.0), (1, 1.0, 0.5), (2, 0.0, 1.0), (3, 1.0, 1.5)]
        );
        let critic = scalars.iter().find(|s| s.tag == "loss/critic").unwrap();
        assert_eq!((critic.step, critic.value), (1, 0.25));

        let mut resumed = EventFile::resume(tmp.path(), &records[..2]).unwrap();
        resumed.append(&record(2, true)).unwrap();
        assert_eq!(resumed.path(), events.path());
        let steps: Vec<_> = read(resumed.path())
            .unwrap()
            .iter()
            .filter(|s| s.tag == "episode/steps")
            .map(|s| s.step)
            .collect();
        assert_eq!(steps, vec![0, 1, 2]);
        assert_eq!(read_start(resumed.path()).unwrap(), start);

        EventFile::create(tmp.path()).unwrap();
        assert_eq!(find(tmp.path()).unwrap().len(), 1, "--force keeps one file");
    }

    #[test]
    fn a_damaged_file_is_refused_naming_where() {
        let tmp = tempfile::tempdir().unwrap();
        let mut events = EventFile::create(tmp.path()).unwrap();
        events.append(&record(0, false)).unwrap();
        let path = events.path().to_path_buf();
        let mut bytes = std::fs::read(&path).unwrap();
        let last = bytes.len() - 6;
        bytes[last] ^= 0xff;
        std::fs::write(&path, &bytes).unwrap();
        let err = read(&path).unwrap_err().to_string();
        assert!(
            err.contains("fails its checksum") && err.contains("tfevents"),
            "{err}"
        );
        std::fs::write(&path, &bytes[..bytes.len() - 2]).unwrap();
        let err = EventFile::resume(tmp.path(), &[]).unwrap_err().to_string();
        assert!(err.contains("cut short"), "{err}");
    }
}
