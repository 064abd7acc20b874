//! The resolved configuration of a run: the algorithm ([`hgb_core::experiment::Config`]) plus
//! a `[run]` table naming the env, the backend and the runtime settings.
//!
//! Precedence: the SPEC's defaults, then a TOML file, then `--set key=value` overrides,
//! then the command line's named flags. Every value is validated before anything is written.
//!
//! ```toml
//! agent = "hgb"
//! [run]
//! env = "hooks-mid"        # a variant name, or a custom map under [run.map]
//! backend = "native"
//! [experiment]
//! episodes = 300
//! [ddpg]
//! gamma = 0.99
//! ```

use hgb_core::experiment::Config;
use hgb_envs::PointEnvConfig;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Where and how a run executes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// The env variant (`hgb envs` lists them); ignored when `map` is given.
    pub env: String,
    /// A custom map instead of a named variant.
    pub map: Option<PointEnvConfig>,
    /// The backend (`hgb backends` lists those compiled in).
    pub backend: String,
    /// Flush subnormal floats to zero (much faster DDPG updates, same losses).
    pub flush_denormals: bool,
    /// Write a checkpoint every this many training episodes (and at the end).
    pub checkpoint_every: usize,
    /// Write a snapshot (graph, trajectory, plan) of the first episode, every this many
    /// episodes and of the last one, into `snapshots/`; 0 writes none.
    pub snapshot_every: usize,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection {
            env: "hooks-mid".into(),
            map: None,
            backend: "native".into(),
            flush_denormals: true,
            checkpoint_every: 25,
            snapshot_every: 10,
        }
    }
}

impl RunSection {
    /// The training env's config: the custom map, or the named variant.
    pub fn env_config(&self) -> Result<PointEnvConfig> {
        let config = match &self.map {
            Some(map) => map.clone(),
            None => PointEnvConfig::variant(&self.env)?,
        };
        config.validate()?;
        Ok(config)
    }

    /// The env's name as it appears in files.
    pub fn env_name(&self) -> &str {
        self.map.as_ref().map_or(&self.env, |m| &m.name)
    }
}

/// The env named on a command line: a variant name (`hgb envs`), or a custom map file
/// (`.toml`), validated.
pub fn env_config(name_or_map: &str) -> Result<PointEnvConfig> {
    if name_or_map.ends_with(".toml") {
        let path = std::path::Path::new(name_or_map);
        let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
        Ok(PointEnvConfig::from_toml_str(&text)?)
    } else {
        Ok(PointEnvConfig::variant(name_or_map)?)
    }
}

/// Everything a run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    pub run: RunSection,
    pub algorithm: Config,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            run: RunSection::default(),
            algorithm: Config::new(hgb_core::agent::AgentKind::Hgb),
        }
    }
}

impl RunConfig {
    /// The defaults with `text` (a TOML document) and then `overrides` (`dotted.key=value`)
    /// applied on top. Unknown keys are refused, naming the key.
    pub fn from_toml(text: &str, overrides: &[String]) -> Result<Self> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| Error::Config(e.to_string()))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Self::from_table(table)
    }

    fn from_table(mut table: toml::Table) -> Result<Self> {
        let run = match table.remove("run") {
            Some(value) => value
                .try_into::<RunSection>()
                .map_err(|e| Error::Config(format!("[run]: {e}")))?,
            None => RunSection::default(),
        };
        table
            .entry("agent")
            .or_insert_with(|| toml::Value::String("hgb".into()));
        let algorithm: Config = toml::Value::Table(table)
            .try_into()
            .map_err(|e| Error::Config(e.to_string()))?;
        Ok(RunConfig { run, algorithm })
    }

    /// Refuses any value out of range, an unknown env and an unknown or missing backend.
    pub fn validate(&self) -> Result<()> {
        self.algorithm.validate()?;
        if self.run.checkpoint_every == 0 {
            return Err(Error::Config(
                "config field `run.checkpoint_every` = 0: must be >= 1".into(),
            ));
        }
        self.run.env_config()?;
        crate::backends::check(&self.run.backend)
    }

    /// The TOML form (written as the run's `config.toml`); reading it back gives the same
    /// config.
    pub fn to_toml(&self) -> Result<String> {
        let mut table =
            toml::Table::try_from(&self.algorithm).map_err(|e| Error::Config(e.to_string()))?;
        let run = toml::Table::try_from(&self.run).map_err(|e| Error::Config(e.to_string()))?;
        table.insert("run".into(), toml::Value::Table(run));
        toml::to_string_pretty(&table).map_err(|e| Error::Config(e.to_string()))
    }
}

/// Applies `dotted.key=value` to `table`; the value is read as TOML (`0.98`, `true`,
/// `[128, 128]`, `"text"`), or taken as a string when it is not valid TOML.
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let (key, raw) = assignment.split_once('=').ok_or_else(|| {
        Error::Config(format!(
            "override `{assignment}` is not of the form key=value"
        ))
    })?;
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let mut parts: Vec<&str> = key.trim().split('.').collect();
    let last = parts
        .pop()
        .filter(|k| !k.is_empty())
        .ok_or_else(|| Error::Config(format!("override `{assignment}` has an empty key")))?;
    let mut node = table;
    for part in parts {
        node = node
            .entry(part)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| {
                Error::Config(format!("override `{assignment}`: `{part}` is not a table"))
            })?;
    }
    node.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use hgb_core::agent::AgentKind;

    #[test]
    fn defaults_are_the_spec_numbers_and_round_trip() {
        let c = RunConfig::from_toml("", &[]).unwrap();
        assert_eq!(c, RunConfig::default());
        assert_eq!(c.algorithm.experiment.episodes, 300);
        assert_eq!(c.algorithm.experiment.collect_episodes, 3000);
        assert_eq!(c.algorithm.ddpg.gamma, 0.99);
        assert_eq!(c.algorithm.sgm.tau, 0.4);
        let back = RunConfig::from_toml(&c.to_toml().unwrap(), &[]).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn file_then_overrides_apply_in_order() {
        let text = "agent = \"hddpg\"\n[ddpg]\ngamma = 0.9\n[run]\nenv = \"oneline-far\"\n";
        let c = RunConfig::from_toml(
            text,
            &[
                "ddpg.gamma=0.5".into(),
                "ddpg.hidden=[32, 16]".into(),
                "run.backend=native".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.algorithm.agent, AgentKind::Hddpg);
        assert_eq!(c.algorithm.ddpg.gamma, 0.5);
        assert_eq!(c.algorithm.ddpg.hidden, vec![32, 16]);
        assert_eq!(c.run.env, "oneline-far");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused_by_name() {
        let err = RunConfig::from_toml("[ddpg]\ngama = 0.9\n", &[])
            .unwrap_err()
            .to_string();
        assert!(err.contains("gama"), "{err}");
        let err = RunConfig::from_toml("[run]\nbackand = \"x\"\n", &[])
            .unwrap_err()
            .to_string();
        assert!(err.contains("backand"), "{err}");
        let c = RunConfig::from_toml("[ddpg]\ngamma = 1.5\n", &[]).unwrap();
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("ddpg.gamma") && err.contains("1.5"), "{err}");
        let c = RunConfig::from_toml("[run]\nenv = \"hooks-near\"\n", &[]).unwrap();
        let err = c.validate().unwrap_err().to_string();
        assert!(
            err.contains("hooks-near") && err.contains("hooks-mid"),
            "{err}"
        );
        let c = RunConfig::from_toml("[run]\nbackend = \"jax\"\n", &[]).unwrap();
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("jax") && err.contains("native"), "{err}");
    }
}
