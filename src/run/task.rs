//! [`Task`] and [`Learner`]: the two interfaces the one reset-free [`super::Controller`]
//! drives. A task is the training env with everything the run measures about it (the
//! deployed-policy evaluation, per-step diagnostics, Figure 3 maps); a learner is one
//! goal-conditioned agent (act, store-and-learn, the success critic's `p(s, g)`).
//!
//! Two families implement them: 4rooms with goal-conditioned DQN ([`super::GridTask`])
//! and the continuous tasks with goal-conditioned SAC ([`super::SacTask`]). A new task of
//! either family is a new [`crate::env`] type behind that family's task; a new family is
//! one file implementing both traits.

use crate::agent::{IntrinsicDiagnostics, NonFinite};
use crate::config::ExperimentConfig;
use crate::config::MethodParts;
use crate::env::Direction;
use crate::error::Result;
use crate::metrics::{EvalRecord, Fig3Record, WalkerDiagnostics};
use crate::seed::{Rng, SeedStream};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::fmt::Debug;

/// One stored transition, labelled by the controller with the phase goal.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition<S, G, A> {
    /// State before the action.
    pub obs: S,
    /// The action.
    pub action: A,
    /// `reward(s', g)` for the phase goal.
    pub reward: f32,
    /// State after the action.
    pub next_obs: S,
    /// The phase goal.
    pub goal: G,
    /// `success(s', g)`: a true terminal state.
    pub terminated: bool,
    /// Cut by a switch, the phase limit or the env horizon (the target bootstraps through
    /// it unless the method treats truncations as terminal).
    pub truncated: bool,
}

/// One goal-conditioned agent as the controller sees it.
pub trait Learner: Clone + Debug + Serialize + DeserializeOwned {
    /// What the agent observes of the env.
    type State: Clone + Debug + Serialize + DeserializeOwned;
    /// A goal (a state, or the part of one that success is about).
    type Goal: Clone + Debug + PartialEq + Serialize + DeserializeOwned;
    /// An action.
    type Action: Clone + Debug + Serialize + DeserializeOwned;
    /// A training action for `s ⊕ g` (exploration included).
    fn act(&mut self, s: &Self::State, g: &Self::Goal) -> Self::Action;
    /// The success critic's `p(s, g)`; `None` when the agent has no success critic.
    fn success_prob(&mut self, s: &Self::State, g: &Self::Goal) -> Option<f32>;
    /// Stores the transition and maybe takes a gradient step; whether it did.
    ///
    /// # Errors
    /// [`NonFinite`] when the step's loss (or SAC's α) came out NaN or infinite.
    fn update(
        &mut self,
        tr: Transition<Self::State, Self::Goal, Self::Action>,
    ) -> std::result::Result<bool, NonFinite>;
    /// Stores a transition without an update call (hindsight relabels).
    fn store(&mut self, tr: Transition<Self::State, Self::Goal, Self::Action>);
    /// After train step `step` (1-based, over the whole run) reached `s2`; `acting` says
    /// whether this agent acted. The reward models of MEDAL's and R3L's backward agents
    /// learn here; an agent without one does nothing (and draws nothing).
    fn after_env_step(&mut self, step: u64, s2: &Self::State, acting: bool);
    /// `V(s_i, g)` for every state, for VaPRL's curriculum: the success critic's value
    /// (at the greedy or deterministic action); `None` without a success critic. Draws no
    /// random numbers.
    fn values(&mut self, states: &[Self::State], goal: &Self::Goal) -> Option<Vec<f32>>;
    /// What the agent's own reward model reports (MEDAL, R3L), if it has one.
    fn intrinsic(&self) -> Option<IntrinsicDiagnostics>;
    /// The last gradient step's scalars by name (its losses; SAC's α and entropy), empty
    /// before the first: what a run's TensorBoard log shows of the agent.
    fn update_scalars(&self) -> Vec<(&'static str, f32)>;
    /// The parameters a viewer needs to run this agent and draw its maps, each named
    /// (`actor`, `success`, `q`): what a [`super::Snapshot`] stores.
    fn snapshot_tensors(&self) -> Vec<(&'static str, &[f32])>;
    /// Puts the tensors `prefix` + the names of [`Learner::snapshot_tensors`] into this
    /// agent's networks (what it acts and maps with; optimisers and targets untouched).
    ///
    /// # Errors
    /// [`crate::Error::Snapshot`] naming a tensor that is missing or of another size.
    fn load_snapshot(&mut self, tensors: &[super::Tensor], prefix: &str) -> Result<()>;
    /// Threads per gradient step (never changes results).
    fn set_threads(&mut self, threads: usize);
    /// Re-creates scratch state after deserialisation.
    fn after_load(&mut self);
    /// Makes the agent whole before it is saved: an agent training on a GPU reads its
    /// targets and optimiser state back. Nothing for an agent on the CPU.
    ///
    /// # Errors
    /// [`crate::Error::Compute`] from the device.
    fn before_save(&mut self) -> Result<()> {
        Ok(())
    }
    /// Brings the networks the agent acts and evaluates with up to date (an agent whose
    /// device step is still in flight reads it back). Nothing for an agent on the CPU.
    fn refresh(&mut self) {}
    /// Whether the networks are up to date, without waiting ([`Learner::refresh`] for a
    /// browser: an agent whose device step is in flight begins or polls its readback).
    /// Always true for an agent on the CPU.
    fn poll_device(&mut self) -> bool {
        true
    }
}

/// The agents a task family builds for a run.
pub struct Agents<L> {
    /// The forward controller (the only one for forward-only methods; shared by both
    /// directions when agents are not separate).
    pub forward: L,
    /// The backward controller, when the method has one and agents are separate.
    pub backward: Option<L>,
}

/// A training env with what the run measures about it.
pub trait Task: Clone + Debug + Serialize + DeserializeOwned {
    /// The agent type that learns this task.
    type Agent: Learner;
    /// The kind of run this family is, as checkpoints name it (`"four-rooms"`,
    /// `"continuous"`).
    const KIND: &'static str;
    /// The task of `config` and its agents (demos already in their replays).
    ///
    /// # Errors
    /// What building the env, the demos or the agents fails with.
    fn build(
        config: &ExperimentConfig,
        parts: &MethodParts,
        seeds: &SeedStream,
    ) -> Result<(Self, Agents<Self::Agent>)>;
    /// The current state.
    fn state(&self) -> State<Self>;
    /// Steps the env; the next state.
    fn step(&mut self, action: &Action<Self>) -> State<Self>;
    /// `success(s', g)`.
    fn success(&self, s2: &State<Self>, g: &Goal<Self>) -> bool;
    /// `reward(s', g)`.
    fn reward(&self, s2: &State<Self>, g: &Goal<Self>) -> f32;
    /// Puts the env back at its initial state distribution (an intervention or an
    /// episodic reset).
    fn reset(&mut self);
    /// The forward goals.
    fn goal_states(&self) -> Vec<Goal<Self>>;
    /// The goal state `s` achieves (hindsight relabelling, curriculum subgoals); `None`
    /// when the task's goals are not states.
    fn achieved_goal(&self, s: &State<Self>) -> Option<Goal<Self>>;
    /// The demonstrations as episodes of `(s, a, s')` in order, forward ones then backward
    /// ones, whatever `use_demo` says: VaPRL's subgoal candidates (the forward ones' states,
    /// a state's index being its timestep) and what its hindsight relabels. Empty when the
    /// task has none.
    ///
    /// # Errors
    /// What loading the demos fails with.
    fn demo_episodes(&self) -> Result<[Vec<DemoEpisode<Self>>; 2]>;
    /// The backward goals.
    fn initial_states(&self) -> Vec<Goal<Self>>;
    /// Per-step bookkeeping after the env stepped from `s` to `s2` in direction `d`
    /// (visitation, falls); must not draw random numbers.
    fn observe(&mut self, d: Direction, s: &State<Self>, s2: &State<Self>);
    /// The deployed-policy evaluation after train step `step` (the forward agent acts).
    fn evaluate(
        &mut self,
        config: &ExperimentConfig,
        forward: &mut Self::Agent,
        rng: &mut Rng,
        step: u64,
    ) -> EvalRecord;
    /// The Figure 3 record after train step `step`, for tasks that have one.
    fn fig3(
        &mut self,
        config: &ExperimentConfig,
        agents: (&mut Self::Agent, Option<&mut Self::Agent>),
        step: u64,
    ) -> Option<Fig3Record>;
    /// The walker's falls and motor shutdowns after `steps` train steps (other tasks:
    /// `None`).
    fn walker(&self, steps: u64) -> Option<WalkerDiagnostics>;
}

/// A task's state type.
pub type State<T> = <<T as Task>::Agent as Learner>::State;
/// A task's goal type.
pub type Goal<T> = <<T as Task>::Agent as Learner>::Goal;
/// A task's action type.
pub type Action<T> = <<T as Task>::Agent as Learner>::Action;
/// One demonstration episode of a task: its transitions `(s, a, s')` in order.
pub type DemoEpisode<T> = Vec<(State<T>, Action<T>, State<T>)>;
