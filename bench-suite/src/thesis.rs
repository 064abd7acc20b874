//! The thesis's results, to compare with: Tables 6 (in-distribution) and 7
//! (out-of-distribution, pretrained on empty-close) of "Combining Graph-Based Planning and
//! Deep Reinforcement Learning", section VII (in /work/shared/seed/000_8cfe1af16d5de976.txt;
//! the means are SPEC §5's table). Success rate over the 300 training episodes, mean and
//! standard error of the mean over 50 runs.

/// The number of runs behind each of the thesis's means.
pub const RUNS: usize = 50;

/// One row of a thesis table: the variant, then (mean, SEM) for H-DDPG and for HGB-DDPG.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub variant: &'static str,
    pub hddpg: (f64, f64),
    pub hgb: (f64, f64),
}

impl Row {
    /// The (mean, SEM) of `agent` (`hddpg` or `hgb`).
    pub fn of(&self, agent: &str) -> (f64, f64) {
        if agent == "hddpg" {
            self.hddpg
        } else {
            self.hgb
        }
    }
}

const fn row(variant: &'static str, hddpg: (f64, f64), hgb: (f64, f64)) -> Row {
    Row {
        variant,
        hddpg,
        hgb,
    }
}

/// Table 6: in-distribution.
pub const TABLE6: [Row; 9] = [
    row("empty-close", (0.80, 0.05), (0.72, 0.06)),
    row("empty-mid", (0.67, 0.07), (0.76, 0.06)),
    row("empty-far", (0.58, 0.07), (0.67, 0.07)),
    row("oneline-close", (0.78, 0.06), (0.80, 0.06)),
    row("oneline-mid", (0.28, 0.06), (0.38, 0.07)),
    row("oneline-far", (0.31, 0.06), (0.46, 0.07)),
    row("hooks-close", (0.11, 0.04), (0.26, 0.06)),
    row("hooks-mid", (0.20, 0.05), (0.35, 0.06)),
    row("hooks-far", (0.00, 0.00), (0.00, 0.00)),
];

/// Table 7: out-of-distribution (pretrained on empty-close).
pub const TABLE7: [Row; 9] = [
    row("empty-close", (1.00, 0.00), (1.00, 0.00)),
    row("empty-mid", (1.00, 0.00), (1.00, 0.00)),
    row("empty-far", (0.99, 0.01), (1.00, 0.00)),
    row("oneline-close", (1.00, 0.00), (1.00, 0.00)),
    row("oneline-mid", (0.50, 0.07), (0.72, 0.06)),
    row("oneline-far", (0.19, 0.05), (0.90, 0.02)),
    row("hooks-close", (0.20, 0.06), (0.63, 0.06)),
    row("hooks-mid", (0.00, 0.00), (0.85, 0.01)),
    row("hooks-far", (0.00, 0.00), (0.33, 0.04)),
];

/// The thesis's row for `variant` in the table of `protocol` (`indist`, `ood-frozen`,
/// `ood-finetune`).
pub fn lookup(protocol: &str, variant: &str) -> Option<Row> {
    let table = if protocol == "indist" {
        &TABLE6
    } else {
        &TABLE7
    };
    table.iter().copied().find(|r| r.variant == variant)
}

/// The nine variants in the thesis's order.
pub fn variants() -> impl Iterator<Item = &'static str> {
    TABLE6.iter().map(|r| r.variant)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_tables_name_every_variant_of_the_envs_crate_and_match_the_spec_means() {
        let mut ours: Vec<&str> = super::variants().collect();
        let mut envs: Vec<&str> = hgb_envs::variant_names().to_vec();
        ours.sort();
        envs.sort();
        assert_eq!(ours, envs);
        assert_eq!(super::lookup("indist", "oneline-far").unwrap().hgb.0, 0.46);
        assert_eq!(
            super::lookup("ood-frozen", "hooks-mid").unwrap().hgb.0,
            0.85
        );
    }
}
