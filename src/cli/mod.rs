//! The `risc` command line (native only).

pub mod bench;
pub mod bench_gpu;
pub mod bench_sac_gpu;
pub mod bench_train;
// Figure 3 renders through egui; without `ui` the command says so (`figure3_absent.rs`).
#[cfg(feature = "ui")]
pub mod figure3;
#[cfg(not(feature = "ui"))]
#[path = "figure3_absent.rs"]
pub mod figure3;
pub mod presets;
pub mod rollout;
pub mod slurm;
pub mod sweep;
pub mod train;
pub mod train_seeds;

use anyhow::{Context, Result};
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use risc::compute::DevicePref;
use risc::config::{EnvName, Method};
use risc::env::RewardType;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A count of at least one (threads, workers): 0 would run nothing, or run anyway with a
/// setting it ignores, so it is refused by name.
pub fn count_parser() -> impl TypedValueParser<Value = usize> {
    clap::builder::StringValueParser::new().try_map(|s| match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("expected a whole number of at least 1, got {s}")),
    })
}

/// Distinct seeds, as `--seeds` gives them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SeedList(pub Vec<u64>);

/// `--seeds`: a range `0-7` (inclusive) or a list `0,3,5` of distinct seeds.
pub fn seeds_parser() -> impl TypedValueParser<Value = SeedList> {
    clap::builder::StringValueParser::new().try_map(|s| parse_seeds(&s).map(SeedList))
}

/// See [`seeds_parser`].
fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("expected seeds as a range `0-7` or a list `0,3,5`, got `{s}`");
    let seeds: Vec<u64> = match s.split_once('-') {
        Some((a, b)) => {
            let (a, b) = (a.trim().parse::<u64>(), b.trim().parse::<u64>());
            match (a, b) {
                (Ok(a), Ok(b)) if a <= b => (a..=b).collect(),
                _ => return Err(bad()),
            }
        }
        None => s
            .split(',')
            .map(|x| x.trim().parse::<u64>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?,
    };
    let distinct: std::collections::BTreeSet<_> = seeds.iter().collect();
    if seeds.is_empty() || distinct.len() != seeds.len() {
        return Err(format!("expected distinct seeds, got `{s}`"));
    }
    Ok(seeds)
}

/// `--env`: the task names of [`EnvName`].
pub fn env_parser() -> impl TypedValueParser<Value = EnvName> {
    PossibleValuesParser::new(EnvName::ALL.map(EnvName::as_str)).try_map(|s| s.parse::<EnvName>())
}

/// `--method`: the config names of [`Method`], with their `-` spellings as aliases.
pub fn method_parser() -> impl TypedValueParser<Value = Method> {
    let names =
        Method::ALL.map(|m| PossibleValue::new(m.as_str()).alias(m.as_str().replace('_', "-")));
    PossibleValuesParser::new(names).try_map(|s| s.parse::<Method>())
}

/// `--gemm`: the names of [`risc::nn::gemm::Engines`].
pub fn gemm_parser() -> impl TypedValueParser<Value = risc::nn::gemm::Engines> {
    use risc::nn::gemm::Engines;
    PossibleValuesParser::new(Engines::ALL.map(Engines::as_str))
        .try_map(|s| Engines::from_name(&s).ok_or_else(|| format!("unknown sgemm engines `{s}`")))
}

/// `--device`.
pub fn device_parser() -> impl TypedValueParser<Value = DevicePref> {
    PossibleValuesParser::new(["auto", "cpu", "gpu"]).try_map(|s| s.parse::<DevicePref>())
}

/// `--reward`.
pub fn reward_parser() -> impl TypedValueParser<Value = RewardType> {
    PossibleValuesParser::new(["sparse", "dense"]).try_map(|s| s.parse::<RewardType>())
}

/// A flag that SIGINT (Ctrl-C), SIGTERM (a scheduler's preemption) and SIGHUP set.
///
/// # Errors
/// If the handler cannot be installed.
pub fn stop_on_signal() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the SIGINT/SIGTERM handler")?;
    Ok(stop)
}
