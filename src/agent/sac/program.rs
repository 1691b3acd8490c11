//! The SAC networks as [`Program`]s for [`crate::compute`] evaluators: critics on
//! `observation ⊕ goal ⊕ action`, the deterministic policy `tanh(mean)`, and the chain
//! "critic at the policy's action" used for success-critic maps over a state slice.

use super::critic::{HeadOutput, TwinCritic};
use super::gaussian::GaussianActor;
use super::mlp::{Mlp, Trunk};
use crate::compute::program::{self, Act, InputKind, Op, ProgramBuilder, Slice};
use crate::compute::{ComputeError, Program};

/// What a critic program outputs per sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CriticOutput {
    /// Every head's value.
    Heads,
    /// The minimum over the (two) heads: the clipped double-Q and the success twin-min.
    Min,
}

/// `trunk(x)` into the columns `out`: `Linear → LayerNorm → tanh`.
fn trunk(b: &mut ProgramBuilder, base: usize, t: &Trunk, x: Slice, out: Slice) {
    let z = b.region(t.dim());
    b.push(Op::Linear {
        src: x,
        dst: Slice::all(z),
        layer: program::shifted_linear(&t.linear, base),
        act: Act::None,
    });
    b.push(Op::LayerNorm {
        src: z,
        dst: out,
        layer: program::shifted_norm(&t.norm(), base),
        act: Act::Tanh,
    });
}

/// `mlp(x)` with ReLUs between layers (and after the last if the MLP says so), the last
/// layer writing `last_act` into `out` when given; returns the last region written.
fn mlp(
    b: &mut ProgramBuilder,
    base: usize,
    m: &Mlp,
    mut x: usize,
    out: Option<(Slice, Act)>,
) -> usize {
    let n = m.layers.len();
    for (i, l) in m.layers.iter().enumerate() {
        let last = i + 1 == n;
        let relu = !last || m.relu_last;
        let (dst, act) = match (last, out) {
            (true, Some((slice, act))) => (slice, if relu { Act::Relu } else { act }),
            _ => (
                Slice::all(b.region(l.out_dim)),
                if relu { Act::Relu } else { Act::None },
            ),
        };
        b.push(Op::Linear {
            src: Slice::all(x),
            dst,
            layer: program::shifted_linear(l, base),
            act,
        });
        x = dst.region;
    }
    x
}

/// The concatenation region `trunk ⊕ action` of `critic` (the heads' input).
fn concat_region(b: &mut ProgramBuilder, critic: &TwinCritic) -> usize {
    b.region(critic.trunk.dim() + critic.act_dim())
}

/// The critic heads on `c = trunk(x) ⊕ action`, the action already in `c`'s last columns;
/// returns the region of the head values.
fn critic_heads(
    b: &mut ProgramBuilder,
    base: usize,
    critic: &TwinCritic,
    x: Slice,
    c: usize,
) -> usize {
    trunk(b, base, &critic.trunk, x, Slice::all(c));
    let v = b.region(critic.heads.len());
    let act = match critic.output {
        HeadOutput::Linear => Act::None,
        HeadOutput::HalfCosine => Act::HalfCosine,
    };
    for (j, head) in critic.heads.iter().enumerate() {
        mlp(b, base, head, c, Some((Slice { region: v, col: j }, act)));
    }
    v
}

/// Stores the head values `v` (or their minimum) and finishes.
fn finish_values(
    mut b: ProgramBuilder,
    critic: &TwinCritic,
    v: usize,
    output: CriticOutput,
) -> Result<Program, ComputeError> {
    let n = critic.heads.len();
    match (output, n) {
        (CriticOutput::Heads, _) | (CriticOutput::Min, 1) => {
            let w = if output == CriticOutput::Heads { n } else { 1 };
            b.push(Op::Store {
                src: Slice::all(v),
                width: w,
                out_col: 0,
            });
            b.finish(w)
        }
        (CriticOutput::Min, 2) => {
            let m = b.region(1);
            b.push(Op::TwinMin {
                src: Slice::all(v),
                second: 1,
                dst: Slice::all(m),
                width: 1,
            });
            b.push(Op::Store {
                src: Slice::all(m),
                width: 1,
                out_col: 0,
            });
            b.finish(1)
        }
        (CriticOutput::Min, n) => Err(ComputeError::Program {
            name: "critic".into(),
            reason: format!("the twin-min needs 1 or 2 heads, the critic has {n}"),
        }),
    }
}

impl TwinCritic {
    /// The critic on dense inputs `observation ⊕ goal ⊕ action`; one parameter vector (the
    /// critic's own slice, as [`super::SacAgent::q_critic_params`] returns it).
    ///
    /// # Errors
    /// [`ComputeError::Program`] for a min over more than two heads.
    pub fn program(&self, name: &str, output: CriticOutput) -> Result<Program, ComputeError> {
        let (i, k) = (self.trunk.in_dim(), self.act_dim());
        let mut b = ProgramBuilder::new(name, InputKind::Dense { dim: i + k });
        let base = b.part(self.num_params());
        let x = b.region(i + k);
        b.push(Op::LoadDense { dst: x });
        let c = concat_region(&mut b, self);
        b.push(Op::Map {
            src: Slice { region: x, col: i },
            dst: Slice {
                region: c,
                col: self.trunk.dim(),
            },
            width: k,
            act: Act::None,
        });
        let v = critic_heads(&mut b, base, self, Slice::all(x), c);
        finish_values(b, self, v, output)
    }
}

/// `tanh(mean)` of the actor on region `x` into the columns `out`.
fn policy_mean(b: &mut ProgramBuilder, base: usize, actor: &GaussianActor, x: usize, out: Slice) {
    let h = b.region(actor.trunk.dim());
    trunk(b, base, &actor.trunk, Slice::all(x), Slice::all(h));
    let f = if actor.mlp.layers.is_empty() {
        h
    } else {
        mlp(b, base, &actor.mlp, h, None)
    };
    b.push(Op::Linear {
        src: Slice::all(f),
        dst: out,
        layer: program::shifted_linear(&actor.mean, base),
        act: Act::Tanh,
    });
}

impl GaussianActor {
    /// The deterministic policy `tanh(mean)` on dense `observation ⊕ goal` inputs; one
    /// parameter vector (the actor's).
    ///
    /// # Errors
    /// Never for a well-formed actor (the program is validated).
    pub fn program(&self, name: &str) -> Result<Program, ComputeError> {
        let i = self.trunk.in_dim();
        let mut b = ProgramBuilder::new(name, InputKind::Dense { dim: i });
        let base = b.part(self.num_params());
        let x = b.region(i);
        b.push(Op::LoadDense { dst: x });
        let a = b.region(self.act_dim());
        policy_mean(&mut b, base, self, x, Slice::all(a));
        b.push(Op::Store {
            src: Slice::all(a),
            width: self.act_dim(),
            out_col: 0,
        });
        b.finish(self.act_dim())
    }
}

/// `critic(x, tanh(mean(x)))` on dense `observation ⊕ goal` inputs: the value of the
/// deterministic policy's action (e.g. the success critic over a 2-D slice of states).
/// Two parameter vectors: the actor's, then the critic's.
///
/// # Errors
/// [`ComputeError::Program`] for a min over more than two heads or mismatched widths.
pub fn policy_value_program(
    name: &str,
    actor: &GaussianActor,
    critic: &TwinCritic,
    output: CriticOutput,
) -> Result<Program, ComputeError> {
    let i = actor.trunk.in_dim();
    if critic.trunk.in_dim() != i || critic.act_dim() != actor.act_dim() {
        return Err(ComputeError::Program {
            name: name.into(),
            reason: "the actor and the critic read different inputs".into(),
        });
    }
    let mut b = ProgramBuilder::new(name, InputKind::Dense { dim: i });
    let actor_base = b.part(actor.num_params());
    let critic_base = b.part(critic.num_params());
    let x = b.region(i);
    b.push(Op::LoadDense { dst: x });
    // The policy's action goes straight into the critic heads' input, after the trunk.
    let c = concat_region(&mut b, critic);
    let action = Slice {
        region: c,
        col: critic.trunk.dim(),
    };
    policy_mean(&mut b, actor_base, actor, x, action);
    let v = critic_heads(&mut b, critic_base, critic, Slice::all(x), c);
    finish_values(b, critic, v, output)
}
