//! The README's examples stay true: its config and custom map parse and validate.

fn toml_blocks() -> Vec<String> {
    let readme = include_str!("../README.md");
    readme
        .split("```toml\n")
        .skip(1)
        .map(|rest| rest.split("```").next().unwrap_or("").to_string())
        .collect()
}

#[test]
fn readme_config_and_map_are_valid() {
    let blocks = toml_blocks();
    assert_eq!(blocks.len(), 2, "the README has a config and a map example");
    let config = hgb::config::RunConfig::from_toml(&blocks[0], &[]).unwrap();
    config.validate().unwrap();
    assert_eq!(config.run.env, "hooks-far");
    let map = hgb_envs::PointEnvConfig::from_toml_str(&blocks[1]).unwrap();
    assert_eq!(map.name, "box");
    assert_eq!(map.walls.len(), 2);
}
