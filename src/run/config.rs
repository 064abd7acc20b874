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

use std::path::PathBuf;

use hgb_core::agent::AgentKind;
use hgb_core::env::EnvSpec;
use hgb_core::experiment::Config;
use hgb_envs::PointEnvConfig;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A Gymnasium goal env a run trains on (`[run.gym]`), built in Python and driven through
/// `hgb.train`: what is recorded of it, so that the run names it and its agent can be rebuilt
/// without it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GymEnv {
    /// Its Gymnasium id (`PointMaze_UMaze-v3`), or the class name of an unregistered env.
    pub id: String,
    /// The keyword arguments it was made with, as JSON (`{"continuing_task": false}`).
    pub kwargs: String,
    /// The sizes of its spaces and its step limit.
    pub obs_dim: usize,
    pub goal_dim: usize,
    pub action_dim: usize,
    pub action_bound: f32,
    pub max_episode_steps: usize,
    /// The maze of a Gymnasium-Robotics maze env (PointMaze, AntMaze), for the pictures.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub maze: Option<MazeMap>,
}

/// A Gymnasium-Robotics maze (`env.unwrapped.maze`): its `maze_map` as rows of `#` (wall) and
/// `.` (free), top row first; its cell size (`maze_size_scaling`); and its centre
/// (`x_map_center`, `y_map_center`), which the env's coordinates are relative to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MazeMap {
    pub rows: Vec<String>,
    pub scale: f64,
    pub x_center: f64,
    pub y_center: f64,
}

impl GymEnv {
    /// The sizes of its spaces.
    pub fn spec(&self) -> EnvSpec {
        EnvSpec {
            obs_dim: self.obs_dim,
            goal_dim: self.goal_dim,
            action_dim: self.action_dim,
            action_bound: self.action_bound,
            max_episode_steps: self.max_episode_steps,
        }
    }
}

/// Where a PointEnv run's collection phase collects: both with the collection's 5-step
/// episodes, starts anywhere and goals 1 to 1.5 away (SPEC section 5).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CollectionEnv {
    /// The SPEC's collection variant: the empty 10 x 10 arena, whatever walls the training
    /// env has.
    #[default]
    Empty,
    /// The training env's arena and walls ([`PointEnvConfig::collection_in`]): the replay
    /// buffer then holds no transition through a wall the training env has.
    Training,
}

/// Where and how a run executes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// The env variant (`hgb envs` lists them); ignored when `map` or `gym` is given.
    pub env: String,
    /// A custom map instead of a named variant.
    pub map: Option<PointEnvConfig>,
    /// A Gymnasium goal env instead of a PointEnv (runs made by `hgb.train` in Python).
    pub gym: Option<GymEnv>,
    /// Where the collection phase of a PointEnv run collects (a run on a Gymnasium env
    /// collects in that env).
    pub collection_env: CollectionEnv,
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
            gym: None,
            collection_env: CollectionEnv::Empty,
            backend: "native".into(),
            flush_denormals: true,
            checkpoint_every: 25,
            snapshot_every: 10,
        }
    }
}

impl RunSection {
    /// The training env's config: the custom map, or the named variant. Refuses a run on a
    /// Gymnasium env, which only Python can build.
    pub fn env_config(&self) -> Result<PointEnvConfig> {
        if let Some(gym) = &self.gym {
            return Err(Error::Config(format!(
                "the run trains on the Gymnasium env `{}`, not a PointEnv: it is built and \
                 stepped from Python (hgb.train, hgb.resume)",
                gym.id
            )));
        }
        let config = match &self.map {
            Some(map) => map.clone(),
            None => PointEnvConfig::variant(&self.env)?,
        };
        config.validate()?;
        Ok(config)
    }

    /// The collection phase's env (see [`CollectionEnv`]).
    pub fn collection_config(&self) -> Result<PointEnvConfig> {
        Ok(match self.collection_env {
            CollectionEnv::Empty => PointEnvConfig::collection(),
            CollectionEnv::Training => self.env_config()?.collection_in(),
        })
    }

    /// The env named on a command line (`--env`, [`env_config`]) in place of the run's own,
    /// or the run's own when none is named.
    pub fn env_config_or(&self, name: Option<&str>) -> Result<PointEnvConfig> {
        match name {
            Some(name) => env_config(name),
            None => self.env_config(),
        }
    }

    /// The env's name as it appears in files.
    pub fn env_name(&self) -> &str {
        match (&self.gym, &self.map) {
            (Some(gym), _) => &gym.id,
            (None, Some(map)) => &map.name,
            (None, None) => &self.env,
        }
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

/// Where a run's config comes from on the command line (`hgb train`'s config flags), in
/// order of precedence: the SPEC's defaults, `--config`, `--set`, then the named flags.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct ConfigArgs {
    /// A TOML config; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Any config field, as `dotted.key=value` (e.g. `ddpg.gamma=0.98`); repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub flags: RunFlags,
}

/// The named flags of `hgb train`, each setting one config field.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct RunFlags {
    /// The agent.
    #[arg(long, value_enum)]
    pub agent: Option<AgentKind>,
    /// The env variant (see `hgb envs`), or a custom map file (`.toml`).
    #[arg(long)]
    pub env: Option<String>,
    /// The backend (see `hgb backends`); native by default.
    #[arg(long)]
    pub backend: Option<String>,
    /// Training episodes (300).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Collection-phase episodes (3000).
    #[arg(long)]
    pub collect_episodes: Option<usize>,
    /// DDPG updates after each episode (200).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Seed of every random generator (0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Snapshot the graph, trajectory and plan of the first episode, every K episodes and of
    /// the last one, into RUN_DIR/snapshots/ (10; 0: none).
    #[arg(long, value_name = "K")]
    pub snapshot_every: Option<usize>,
}

impl RunFlags {
    /// Sets the fields the flags name; `--env` names a variant, or a map file (`.toml`),
    /// read here.
    pub fn apply(&self, config: &mut RunConfig) -> Result<()> {
        let (run, algorithm) = (&mut config.run, &mut config.algorithm);
        let experiment = &mut algorithm.experiment;
        set(&mut algorithm.agent, self.agent);
        set(&mut run.backend, self.backend.clone());
        set(&mut experiment.episodes, self.episodes);
        set(&mut experiment.collect_episodes, self.collect_episodes);
        set(&mut experiment.iterations, self.iterations);
        set(&mut experiment.seed, self.seed);
        set(&mut run.snapshot_every, self.snapshot_every);
        match &self.env {
            Some(map) if map.ends_with(".toml") => {
                run.map = Some(env_config(map)?);
                run.gym = None;
            }
            Some(name) => {
                run.env = name.clone();
                run.map = None;
                run.gym = None;
            }
            None => {}
        }
        Ok(())
    }
}

/// `*field = value` when there is a value.
fn set<T>(field: &mut T, value: Option<T>) {
    if let Some(value) = value {
        *field = value;
    }
}

impl ConfigArgs {
    /// The resolved, validated config: the defaults, the `--config` file, the `--set`
    /// overrides, then the named flags.
    pub fn resolve(&self) -> Result<RunConfig> {
        let text = match &self.config {
            Some(path) => std::fs::read_to_string(path).map_err(Error::io(path))?,
            None => String::new(),
        };
        let mut config = RunConfig::from_toml(&text, &self.set)?;
        self.flags.apply(&mut config)?;
        config.validate()?;
        Ok(config)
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
        let mut table = parse_document(text)?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Self::from_table(table)
    }

    fn from_table(mut table: toml::Table) -> Result<Self> {
        let run = match table.remove("run") {
            Some(value) => value
                .try_into::<RunSection>()
                .map_err(|source| Error::ConfigToml {
                    what: "[run]".into(),
                    source,
                })?,
            None => RunSection::default(),
        };
        table
            .entry("agent")
            .or_insert_with(|| toml::Value::String("hgb".into()));
        let given = |section: &str, key: &str| {
            table
                .get(section)
                .and_then(|s| s.as_table())
                .is_some_and(|s| s.contains_key(key))
        };
        let given = [
            given("sgm", "tau"),
            given("sgm", "max_distance"),
            given("planner", "close_enough"),
            given("sgm", "clip_twc"),
        ];
        let mut algorithm: Config =
            toml::Value::Table(table)
                .try_into()
                .map_err(|source| Error::ConfigToml {
                    what: "the algorithm's fields".into(),
                    source,
                })?;
        // The thresholds in the distance's unit default to its kind's values.
        let t = algorithm.distance.kind.default_thresholds();
        let [tau, max_distance, close_enough, clip_twc] = given;
        if !tau {
            algorithm.sgm.tau = t.tau;
        }
        if !max_distance {
            algorithm.sgm.max_distance = t.max_distance;
        }
        if !close_enough {
            algorithm.planner.close_enough = t.close_enough;
        }
        if !clip_twc {
            algorithm.sgm.clip_twc = t.clip_twc;
        }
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
        if self.run.gym.is_none() {
            self.run.env_config()?;
        }
        crate::backends::check(&self.run.backend)
    }

    /// The TOML form (written as the run's `config.toml`); reading it back gives the same
    /// config.
    pub fn to_toml(&self) -> Result<String> {
        let mut table = toml::Table::try_from(&self.algorithm).map_err(Error::ConfigWrite)?;
        let run = toml::Table::try_from(&self.run).map_err(Error::ConfigWrite)?;
        table.insert("run".into(), toml::Value::Table(run));
        let mut value = toml::Value::Table(table);
        shortest_floats(&mut value);
        toml::to_string_pretty(&value).map_err(Error::ConfigWrite)
    }
}

/// Writes every float that is an `f32` widened (`gamma = 0.99` arrives as
/// 0.9900000095367432) as the shortest decimal that reads back to that `f32`: the value as
/// it was given. It reads back to the same `f32`, and to the same `f64` where the field is
/// an `f64` that holds a value of `f32` precision.
fn shortest_floats(value: &mut toml::Value) {
    match value {
        toml::Value::Float(x) => {
            let narrow = *x as f32;
            if f64::from(narrow) == *x
                && let Ok(shortest) = narrow.to_string().parse::<f64>()
                && shortest as f32 == narrow
            {
                *x = shortest;
            }
        }
        toml::Value::Array(items) => items.iter_mut().for_each(shortest_floats),
        toml::Value::Table(table) => table.iter_mut().for_each(|(_, v)| shortest_floats(v)),
        _ => {}
    }
}

fn parse_document(text: &str) -> Result<toml::Table> {
    toml::from_str(text).map_err(|source| Error::ConfigToml {
        what: "not a valid TOML document".into(),
        source,
    })
}

/// A TOML config document as the `dotted.key=value` overrides that set the same fields, one
/// per value: `RunConfig::from_toml("", &toml_overrides(text)?)` is
/// `RunConfig::from_toml(text, &[])` (`hgb-bench results --config` records a file this way).
pub fn toml_overrides(text: &str) -> Result<Vec<String>> {
    fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
        for (key, value) in table {
            match value {
                toml::Value::Table(inner) => flatten(&format!("{prefix}{key}."), inner, out),
                value => out.push(format!("{prefix}{key}={value}")),
            }
        }
    }
    let mut out = Vec::new();
    flatten("", &parse_document(text)?, &mut out);
    Ok(out)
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
    fn the_collection_collects_in_the_empty_arena_unless_told_the_training_env() {
        let spec = RunConfig::from_toml("[run]\nenv = \"hooks-far\"", &[]).unwrap();
        assert_eq!(
            spec.run.collection_config().unwrap(),
            PointEnvConfig::collection()
        );
        let walls = [
            "run.env=\"hooks-far\"".into(),
            "run.collection_env=\"training\"".into(),
        ];
        let c = RunConfig::from_toml("", &walls).unwrap();
        let collection = c.run.collection_config().unwrap();
        assert_eq!(
            collection.walls,
            PointEnvConfig::variant("hooks-far").unwrap().walls
        );
        assert_eq!(collection.max_episode_steps, 5);
        assert!(
            c.to_toml()
                .unwrap()
                .contains("collection_env = \"training\"")
        );
        let err = RunConfig::from_toml("", &["run.collection_env=\"walls\"".into()]);
        let err = err.unwrap_err();
        let source = std::error::Error::source(&err).expect("the TOML error");
        let message = format!("{err}: {source}");
        assert!(
            message.contains("`walls`") && message.contains("`training`"),
            "{message}"
        );
    }

    #[test]
    fn f32_fields_are_written_as_they_were_given() {
        let c = RunConfig::from_toml("", &["ddpg.tau=0.007".into()]).unwrap();
        let text = c.to_toml().unwrap();
        for line in [
            "gamma = 0.99\n",
            "tau = 0.007\n",
            "tau = 0.4\n",
            "lr = 0.0003\n",
        ] {
            assert!(text.contains(line), "{line:?} not in\n{text}");
        }
        assert!(!text.contains("0.99000000"), "{text}");
        assert_eq!(RunConfig::from_toml(&text, &[]).unwrap(), c);
    }

    #[test]
    fn her_s_strategy_alone_takes_sb3_s_four_goals() {
        let c = RunConfig::from_toml("", &["ddpg.her.strategy=future".into()]).unwrap();
        assert_eq!(c.algorithm.ddpg.her.map(|h| h.k), Some(4));
        let c = RunConfig::from_toml("", &["ddpg.her={strategy=\"future\", k=2}".into()]);
        assert_eq!(c.unwrap().algorithm.ddpg.her.map(|h| h.k), Some(2));
    }

    #[test]
    fn a_document_and_its_overrides_give_the_same_config() {
        let text = "agent = \"hddpg\"\n[ddpg]\nher = { strategy = \"future\", k = 4 }\n\
                    hidden = [64, 32]\n[sgm]\ntau = 0.3\n[run]\nenv = \"hooks-far\"\n\
                    [run.map]\nname = \"box\"\nsampling = { mode = \"disks\", radius = 1.0 }\n";
        let overrides = toml_overrides(text).unwrap();
        assert!(
            overrides.contains(&"ddpg.her.k=4".to_string()),
            "{overrides:?}"
        );
        assert!(
            overrides.contains(&"ddpg.hidden=[64, 32]".to_string()),
            "{overrides:?}"
        );
        let from_doc = RunConfig::from_toml(text, &[]).unwrap();
        assert_ne!(from_doc, RunConfig::default());
        assert_eq!(RunConfig::from_toml("", &overrides).unwrap(), from_doc);
        let preset = std::fs::read_to_string("presets/hgb-plus.toml").unwrap();
        assert_eq!(
            RunConfig::from_toml("", &toml_overrides(&preset).unwrap()).unwrap(),
            RunConfig::from_toml(&preset, &[]).unwrap()
        );
        let err = toml_overrides("[ddpg\n").unwrap_err().to_string();
        assert!(err.contains("TOML"), "{err}");
    }

    #[test]
    fn a_learned_distance_brings_its_thresholds_unless_they_are_set() {
        use hgb_core::distance::DistanceKind;
        let c = RunConfig::from_toml("", &["distance.kind=critic".into()]).unwrap();
        let t = DistanceKind::Critic.default_thresholds();
        let a = &c.algorithm;
        assert_eq!(a.distance.kind, DistanceKind::Critic);
        assert_eq!(
            (
                a.sgm.tau,
                a.sgm.max_distance,
                a.planner.close_enough,
                a.sgm.clip_twc
            ),
            (t.tau, t.max_distance, t.close_enough, true)
        );
        assert_eq!(
            a,
            &Config::with_distance(AgentKind::Hgb, DistanceKind::Critic)
        );
        // a value given is kept, the others still follow the kind
        let text = "[distance]\nkind = \"distributional\"\n[sgm]\ntau = 2.5\n";
        let c = RunConfig::from_toml(text, &["planner.close_enough=0.25".into()]).unwrap();
        let t = DistanceKind::Distributional.default_thresholds();
        let a = &c.algorithm;
        assert_eq!(
            (a.sgm.tau, a.sgm.max_distance, a.planner.close_enough),
            (2.5, t.max_distance, 0.25)
        );
        // and the written config reads back the same
        let back = RunConfig::from_toml(&c.to_toml().unwrap(), &[]).unwrap();
        assert_eq!(back, c);
        // a kind that is none is refused, naming the field
        let e = RunConfig::from_toml("", &["distance.kind=oracle".into()]).unwrap_err();
        assert!(format!("{:#}", anyhow::Error::new(e)).contains("oracle"));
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
        // the key is named by the TOML error, the source of the config error
        let chain = |e: Error| format!("{:#}", anyhow::Error::new(e));
        let err = chain(RunConfig::from_toml("[ddpg]\ngama = 0.9\n", &[]).unwrap_err());
        assert!(err.starts_with("config: ") && err.contains("gama"), "{err}");
        let err = chain(RunConfig::from_toml("[run]\nbackand = \"x\"\n", &[]).unwrap_err());
        assert!(err.contains("[run]") && err.contains("backand"), "{err}");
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

    #[test]
    fn named_flags_set_their_fields_over_the_file_and_the_overrides() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("run.toml");
        std::fs::write(
            &file,
            "agent = \"hgb\"\n[experiment]\nepisodes = 7\nseed = 3\n[ddpg]\ngamma = 0.9\n",
        )
        .unwrap();
        let map = dir.path().join("box.toml");
        std::fs::write(
            &map,
            "name = \"box\"\nsampling = { mode = \"disks\", radius = 1.0 }\n",
        )
        .unwrap();
        let mut args = ConfigArgs {
            config: Some(file),
            set: vec!["experiment.episodes=8".into(), "ddpg.gamma=0.95".into()],
            flags: RunFlags::default(),
        };
        // the file, then --set
        let c = args.resolve().unwrap();
        assert_eq!(c.algorithm.experiment.episodes, 8);
        assert_eq!(c.algorithm.experiment.seed, 3);
        assert_eq!(c.algorithm.ddpg.gamma, 0.95);
        // then every named flag, each over both
        args.flags = RunFlags {
            agent: Some(AgentKind::Hddpg),
            env: Some("oneline-far".into()),
            backend: Some("native".into()),
            episodes: Some(9),
            collect_episodes: Some(11),
            iterations: Some(12),
            seed: Some(13),
            snapshot_every: Some(0),
        };
        let c = args.resolve().unwrap();
        let e = &c.algorithm.experiment;
        assert_eq!(c.algorithm.agent, AgentKind::Hddpg);
        assert_eq!((c.run.env.as_str(), &c.run.map), ("oneline-far", &None));
        assert_eq!(c.run.backend, "native");
        assert_eq!((e.episodes, e.collect_episodes, e.iterations), (9, 11, 12));
        assert_eq!((e.seed, c.run.snapshot_every), (13, 0));
        assert_eq!(c.algorithm.ddpg.gamma, 0.95);
        // a map file for --env
        args.flags.env = Some(map.display().to_string());
        let c = args.resolve().unwrap();
        assert_eq!(c.run.env_name(), "box");
        // a flag out of range is refused by name
        args.flags.episodes = Some(0);
        let err = args.resolve().unwrap_err().to_string();
        assert!(err.contains("experiment.episodes"), "{err}");
    }

    #[test]
    fn the_command_line_names_agents_as_the_files_do() {
        use clap::ValueEnum;
        for kind in AgentKind::value_variants() {
            let value = kind.to_possible_value().unwrap();
            assert_eq!(value.get_name(), kind.name());
        }
    }
}
