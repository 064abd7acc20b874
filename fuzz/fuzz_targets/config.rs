//! Any text as a run config: parsed, validated, and (when valid) written back and reread,
//! without a panic, and the round trip gives the same config.
#![no_main]

use hgb::run::config::RunConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let Ok(config) = RunConfig::from_toml(text, &[]) else {
        return;
    };
    if config.validate().is_ok() {
        let back = RunConfig::from_toml(&config.to_toml().expect("a valid config serialises"), &[])
            .expect("a written config reads back");
        assert_eq!(back, config);
    }
});
