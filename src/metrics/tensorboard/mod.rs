//! TensorBoard event files: a run directory's `tb/` (on by default; `tensorboard = false`
//! turns it off), which `tensorboard --logdir runs/` shows beside every other run, and
//! `wandb sync --sync-tensorboard` uploads to Weights & Biases.
//!
//! One file per run, `tb/events.out.tfevents.<unix seconds>.<host>`, written by
//! [`TensorBoardLog`] on TensorFlow's record format ([`EventFile`]: prost messages, masked
//! CRC-32C). Its length is part of every checkpoint, as the CSVs' are, so a resumed run
//! cuts it back and writes each step once. Wall times are the only part that differs
//! between two runs of one seed.
//!
//! | tag | at | value |
//! |---|---|---|
//! | `eval/success`, `eval/return`, `eval/success_all_states` | each row of `eval.csv` | its columns |
//! | `phases/<direction>/length`, `…/success_prob` | each row of `phases.csv` | its columns |
//! | `phases/<direction>/end_<label>` | each row of `phases.csv` | 1 for its `end`, 0 for the other three labels |
//! | `train/switch_rate` | every `tensorboard_frequency` steps | switches per phase end since the last |
//! | `train/{phases,switches,resets,interventions,updates}` | same | running counts |
//! | `agent/<forward\|backward\|shared>/<name>` | same | the agent's last gradient step: SAC's `critic_loss`, `success_loss`, `actor_loss`, `alpha`, `entropy` (−mean log π); DQN's `q_loss`, `success_loss`, `unique_inputs` |
//! | `baseline/<field>`, `walker/<field>` | same | [`super::BaselineDiagnostics`], [`super::WalkerDiagnostics`] |
//! | `fig3/<map>` (images), `fig3/optimal_q_gap_pct` | each record of `fig3.jsonl` (4rooms) | the maps of [`super::Fig3Record`] |

mod event_file;
mod map_image;
mod proto;
mod run_log;

pub use event_file::{
    EVENT_FILE_PREFIX, EventFile, FILE_VERSION, decode_records, encode_record, event_files,
    masked_crc, read_events,
};
pub use map_image::{CELL_PX, MapImage};
pub use proto::{Datum, Event, Image, Summary, Value, What};
pub use run_log::{TensorBoardCursor, TensorBoardLog};
