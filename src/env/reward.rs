//! [`RewardType`]: the reward a task reports, sparse or EARL's shaped one.

use serde::{Deserialize, Serialize};

/// Which reward the task reports (`reward_type`; RISC uses `sparse`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardType {
    /// `1[success]` (default).
    #[default]
    Sparse,
    /// EARL's shaped reward (each task's `dense_reward`).
    Dense,
}

impl std::str::FromStr for RewardType {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sparse" => Ok(Self::Sparse),
            "dense" => Ok(Self::Dense),
            other => Err(format!(
                "unknown reward `{other}`: expected sparse or dense"
            )),
        }
    }
}
