//! [`TrainDevice`]: where a playground run's SAC agents train — the CPU, or a GPU through
//! the training tape (`agent::sac::tape`), set up asynchronously because a browser's
//! adapter arrives in a future. The `train_on` control picks it: `cpu`; `auto`, a hardware
//! adapter if there is one, else the CPU with the reason shown; `gpu`, any adapter,
//! software ones (SwiftShader, lavapipe) included, and an error without one.

use crate::compute::{DevicePref, GpuOptions, GpuTape, SharedTape, TapeRunner};
use crate::run::{ContinuousTrainer, Run};
use std::sync::{Arc, Mutex};

/// The GPU tapes of a run's agents (forward, then backward; `None`: an agent that stays on
/// the CPU), once the adapter answered.
type Arrival = Arc<Mutex<Option<Result<Vec<Option<GpuTape>>, String>>>>;

/// Where a run's agents train (see the module docs).
pub enum TrainDevice {
    /// The CPU; with the reason when a GPU was asked for and is not there (or the task's
    /// agent has no tape: the 4rooms DQN).
    Cpu(Option<String>),
    /// Waiting for the adapter `pref` asked for: the tapes arrive here.
    Requesting(DevicePref, Arrival),
    /// On the device named.
    Gpu(String),
    /// `gpu` was asked for and no adapter works: the run does not train.
    Failed(String),
}

impl std::fmt::Debug for TrainDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainDevice::Cpu(why) => write!(f, "Cpu({why:?})"),
            TrainDevice::Requesting(p, _) => write!(f, "Requesting({p:?})"),
            TrainDevice::Gpu(name) => write!(f, "Gpu({name})"),
            TrainDevice::Failed(why) => write!(f, "Failed({why})"),
        }
    }
}

impl TrainDevice {
    /// Starts setting up `pref`'s device for `run` (natively it is ready on return; in the
    /// browser the adapter answers on a later turn of the event loop).
    pub fn request(pref: DevicePref, run: &Run) -> Self {
        if pref == DevicePref::Cpu {
            return TrainDevice::Cpu(None);
        }
        let Run::Continuous(t) = run else {
            return TrainDevice::Cpu(Some("the 4rooms DQN trains on the CPU".into()));
        };
        let tapes = match t.training_tapes() {
            Ok(tapes) => tapes,
            Err(e) => return TrainDevice::Cpu(Some(e.to_string())),
        };
        let arrival: Arrival = Arc::default();
        let slot = Arc::clone(&arrival);
        let options = GpuOptions {
            allow_software: pref == DevicePref::Gpu,
            chunk_limit: None,
        };
        crate::platform::spawn(async move {
            let mut runners = Vec::new();
            for tape in tapes {
                runners.push(match tape {
                    Some(t) => match GpuTape::new(t.tape, 1, options).await {
                        Ok(g) => Some(g),
                        Err(e) => {
                            *lock(&slot) = Some(Err(e.to_string()));
                            return;
                        }
                    },
                    None => None,
                });
            }
            *lock(&slot) = Some(Ok(runners));
        });
        TrainDevice::Requesting(pref, arrival)
    }

    /// Whether the adapter has not answered yet (the run waits for it).
    pub fn requesting(&self) -> bool {
        matches!(self, TrainDevice::Requesting(..))
    }

    /// Whether the run may train: the adapter answered, and `gpu` did not fail.
    pub fn ready(&self) -> bool {
        matches!(self, TrainDevice::Cpu(_) | TrainDevice::Gpu(_))
    }

    /// Moves `t`'s agents onto the tapes once they arrived. Returns an error for the run
    /// when `gpu` was asked for and no adapter works; `auto` falls back to the CPU.
    pub fn settle(&mut self, t: &mut ContinuousTrainer) -> Result<(), String> {
        let TrainDevice::Requesting(pref, arrival) = self else {
            return Ok(());
        };
        let Some(arrived) = lock(arrival).take() else {
            return Ok(());
        };
        let pref = *pref;
        let placed = arrived.and_then(|runners| {
            let shared = runners
                .into_iter()
                .map(|r| {
                    r.map(|g| {
                        let runner: Box<dyn TapeRunner + Send> = Box::new(g);
                        SharedTape::new(runner, std::time::Duration::ZERO).map(|s| (Arc::new(s), 0))
                    })
                    .transpose()
                })
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| e.to_string())?;
            t.train_on_tapes(&shared).map_err(|e| e.to_string())
        });
        match placed {
            Ok(names) => {
                *self = TrainDevice::Gpu(names.join("; "));
                Ok(())
            }
            Err(why) if pref == DevicePref::Auto => {
                *self = TrainDevice::Cpu(Some(why));
                Ok(())
            }
            Err(why) => {
                let message = format!("train on gpu: {why}");
                *self = TrainDevice::Failed(message.clone());
                Err(message)
            }
        }
    }

    /// What the page shows: `trains on: cpu`, the adapter, or why not the GPU.
    pub fn text(&self) -> String {
        match self {
            TrainDevice::Cpu(None) => "trains on: cpu".into(),
            TrainDevice::Cpu(Some(why)) => format!("trains on: cpu ({why})"),
            TrainDevice::Requesting(..) => "trains on: asking for a GPU adapter…".into(),
            TrainDevice::Gpu(name) => format!("trains on: {name}"),
            TrainDevice::Failed(why) => format!("trains on: nothing ({why})"),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}
