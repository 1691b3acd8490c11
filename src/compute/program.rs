//! A network as a list of layer operations over one per-sample activation arena: the form
//! both evaluators run (the CPU reference with the `nn` layers, the GPU with one WGSL
//! pipeline per operation kind).
//!
//! The arena holds `regions`, each `width` floats per sample and laid out region-major
//! (`region r, sample n, column j` at `base_r(batch) + n·width_r + j`). Layer descriptors
//! are the `nn` ones, with offsets into the program's weight vector: the networks'
//! parameter vectors concatenated in [`Program::parts`] order, then [`Program::consts`].

use super::ComputeError;
use crate::nn::{Conv2d, LayerNorm, Linear};

/// What a program reads per sample.
#[derive(Clone, Debug, PartialEq)]
pub enum InputKind {
    /// A `side × side` gridworld: per sample the agent cell (or none) and the goal cell,
    /// expanded to the 3-channel map `agent | walls | goal` by [`Op::EncodeGrid`].
    Grid {
        /// Grid side (19 for 4rooms).
        side: usize,
    },
    /// `dim` floats per sample (e.g. `observation ⊕ goal ⊕ action`).
    Dense {
        /// Floats per sample.
        dim: usize,
    },
}

/// The nonlinearity fused after an operation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Act {
    /// Identity.
    None,
    /// `max(x, 0)`.
    Relu,
    /// `tanh x`.
    Tanh,
    /// The DQN success head `σ(x − c)`.
    ShiftedSigmoid(f32),
    /// The SAC success head `(1 − cos x)/2`.
    HalfCosine,
}

impl Act {
    /// The code the shaders switch on (see `shaders::prelude`).
    pub fn code(self) -> u32 {
        match self {
            Act::None => 0,
            Act::Relu => 1,
            Act::Tanh => 2,
            Act::ShiftedSigmoid(_) => 3,
            Act::HalfCosine => 4,
        }
    }

    /// The constant the activation takes (the sigmoid's shift), else 0.
    pub fn constant(self) -> f32 {
        match self {
            Act::ShiftedSigmoid(c) => c,
            _ => 0.0,
        }
    }
}

/// Columns `col..` of a region.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slice {
    /// Region index.
    pub region: usize,
    /// First column.
    pub col: usize,
}

impl Slice {
    /// A whole region from column 0.
    pub fn all(region: usize) -> Self {
        Self { region, col: 0 }
    }
}

/// One operation. Layer descriptors carry offsets into the program's weight vector.
#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    /// The 4rooms input maps of each sample into region `dst` (`3·side²` wide); the wall
    /// map is `side²` floats at `walls` in the weight vector.
    EncodeGrid {
        /// Destination region.
        dst: usize,
        /// Offset of the wall map.
        walls: usize,
    },
    /// The dense input of each sample into region `dst`.
    LoadDense {
        /// Destination region.
        dst: usize,
    },
    /// A valid stride-1 convolution from region `src` to region `dst`, then `act`.
    Conv2d {
        /// Input region (`in_c·h·w` wide).
        src: usize,
        /// Output region (`out_c·oh·ow` wide).
        dst: usize,
        /// The layer.
        layer: Conv2d,
        /// Fused activation.
        act: Act,
    },
    /// `x·Wᵀ + b` from the `in_dim` columns at `src` into `dst`, then `act`.
    Linear {
        /// Input columns (`in_dim` of them), in another region than `dst`.
        src: Slice,
        /// Output columns.
        dst: Slice,
        /// The layer.
        layer: Linear,
        /// Fused activation.
        act: Act,
    },
    /// LayerNorm from region `src` to the `dim` columns at `dst`, then `act`.
    LayerNorm {
        /// Input region (`dim` wide).
        src: usize,
        /// Output columns, in another region than `src`.
        dst: Slice,
        /// The layer.
        layer: LayerNorm,
        /// Fused activation.
        act: Act,
    },
    /// `width` columns copied through `act` (identity for concatenations).
    Map {
        /// Source columns.
        src: Slice,
        /// Destination columns.
        dst: Slice,
        /// Columns.
        width: usize,
        /// Applied activation.
        act: Act,
    },
    /// `max` over the whole of region `src` into one column.
    RowMax {
        /// Input region.
        src: usize,
        /// Destination column.
        dst: Slice,
    },
    /// Element-wise `min(src[j], src[j + second])` for `width` columns.
    TwinMin {
        /// First head's columns.
        src: Slice,
        /// Distance in columns from the first head to the second.
        second: usize,
        /// Destination columns.
        dst: Slice,
        /// Columns.
        width: usize,
    },
    /// `width` columns into the program's output at column `out_col`.
    Store {
        /// Source columns.
        src: Slice,
        /// Columns.
        width: usize,
        /// First output column.
        out_col: usize,
    },
}

/// A network (or a chain of networks) in evaluator form. Build one with [`ProgramBuilder`].
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    /// A short name for logs and benchmarks.
    pub name: String,
    /// What is read per sample.
    pub input: InputKind,
    /// Region widths (floats per sample).
    pub regions: Vec<usize>,
    /// The operations, in order.
    pub ops: Vec<Op>,
    /// Output floats per sample.
    pub out_width: usize,
    /// Lengths of the parameter vectors the caller passes, in order.
    pub parts: Vec<usize>,
    /// Constant data after the parts (e.g. the wall map).
    pub consts: Vec<f32>,
}

impl Program {
    /// Length of the weight vector (`Σ parts + consts`).
    pub fn weights_len(&self) -> usize {
        self.parts.iter().sum::<usize>() + self.consts.len()
    }

    /// Input words per sample (two cell indices, or the dense width).
    pub fn input_words(&self) -> usize {
        match self.input {
            InputKind::Grid { .. } => 2,
            InputKind::Dense { dim } => dim,
        }
    }

    /// Arena floats per sample.
    pub fn arena_per_sample(&self) -> usize {
        self.regions.iter().sum()
    }

    /// Start of region `r` for a chunk of `batch` samples.
    pub fn region_base(&self, r: usize, batch: usize) -> usize {
        self.regions[..r].iter().sum::<usize>() * batch
    }

    /// Where slice `s` starts for a chunk of `batch` samples, and the floats between
    /// consecutive samples (its region's width).
    pub fn locate(&self, s: Slice, batch: usize) -> (usize, usize) {
        (
            self.region_base(s.region, batch) + s.col,
            self.regions[s.region],
        )
    }

    /// Multiply–adds per sample (convolutions and linear layers).
    pub fn macs_per_sample(&self) -> usize {
        self.ops
            .iter()
            .map(|op| match op {
                Op::Conv2d { layer, .. } => layer.out_len() * layer.patch_len(),
                Op::Linear { layer, .. } => layer.in_dim * layer.out_dim,
                _ => 0,
            })
            .sum()
    }

    /// Checks every operation against the region widths and the weight vector.
    ///
    /// # Errors
    /// [`ComputeError::Program`] naming the operation and what does not fit.
    pub fn validate(&self) -> Result<(), ComputeError> {
        let bad = |i: usize, what: String| ComputeError::Program {
            name: self.name.clone(),
            reason: format!("op {i}: {what}"),
        };
        let w = self.weights_len();
        let width = |r: usize| self.regions.get(r).copied();
        let fits = |s: Slice, n: usize| width(s.region).is_some_and(|w| s.col + n <= w);
        for (i, op) in self.ops.iter().enumerate() {
            let ok = match op {
                Op::EncodeGrid { dst, walls } => match self.input {
                    InputKind::Grid { side } => {
                        width(*dst) == Some(3 * side * side) && walls + side * side <= w
                    }
                    InputKind::Dense { .. } => false,
                },
                Op::LoadDense { dst } => match self.input {
                    InputKind::Dense { dim } => width(*dst) == Some(dim),
                    InputKind::Grid { .. } => false,
                },
                Op::Conv2d {
                    src, dst, layer, ..
                } => {
                    src < dst
                        && width(*src) == Some(layer.in_len())
                        && width(*dst) == Some(layer.out_len())
                        && layer.offset + layer.num_params() <= w
                }
                Op::Linear {
                    src, dst, layer, ..
                } => {
                    src.region != dst.region
                        && fits(*src, layer.in_dim)
                        && fits(*dst, layer.out_dim)
                        && layer.offset + layer.num_params() <= w
                }
                Op::LayerNorm {
                    src, dst, layer, ..
                } => {
                    *src != dst.region
                        && width(*src) == Some(layer.dim)
                        && fits(*dst, layer.dim)
                        && layer.offset + layer.num_params() <= w
                }
                Op::Map {
                    src, dst, width: n, ..
                } => fits(*src, *n) && fits(*dst, *n),
                Op::RowMax { src, dst } => width(*src).is_some_and(|w| w > 0) && fits(*dst, 1),
                Op::TwinMin {
                    src,
                    second,
                    dst,
                    width: n,
                } => fits(*src, n + second) && *second >= *n && fits(*dst, *n),
                Op::Store {
                    src,
                    width: n,
                    out_col,
                } => fits(*src, *n) && out_col + n <= self.out_width,
            };
            if !ok {
                return Err(bad(
                    i,
                    format!("{op:?} does not fit the regions {:?}", self.regions),
                ));
            }
        }
        Ok(())
    }

    /// The weight vector of `parts` (each as long as [`Program::parts`] says), then the
    /// constants.
    ///
    /// # Errors
    /// [`ComputeError::Weights`] when the count or a length does not match.
    pub fn weights(&self, parts: &[&[f32]]) -> Result<Vec<f32>, ComputeError> {
        self.check_parts(parts)?;
        let mut w = Vec::with_capacity(self.weights_len());
        for p in parts {
            w.extend_from_slice(p);
        }
        w.extend_from_slice(&self.consts);
        Ok(w)
    }

    /// Checks that `parts` matches [`Program::parts`].
    ///
    /// # Errors
    /// [`ComputeError::Weights`] when the count or a length does not match.
    pub fn check_parts(&self, parts: &[&[f32]]) -> Result<(), ComputeError> {
        let lens: Vec<usize> = parts.iter().map(|p| p.len()).collect();
        if lens != self.parts {
            return Err(ComputeError::Weights {
                name: self.name.clone(),
                expected: self.parts.clone(),
                got: lens,
            });
        }
        Ok(())
    }
}

/// Builds a [`Program`]: declare the weight parts, the regions, then the operations.
#[derive(Debug)]
pub struct ProgramBuilder {
    program: Program,
}

impl ProgramBuilder {
    /// An empty program reading `input`.
    pub fn new(name: impl Into<String>, input: InputKind) -> Self {
        Self {
            program: Program {
                name: name.into(),
                input,
                regions: Vec::new(),
                ops: Vec::new(),
                out_width: 0,
                parts: Vec::new(),
                consts: Vec::new(),
            },
        }
    }

    /// Declares the next parameter vector (`len` floats); returns its offset in the
    /// weight vector, to add to the offsets of its layers.
    pub fn part(&mut self, len: usize) -> usize {
        assert!(
            self.program.consts.is_empty(),
            "declare every part before the constants"
        );
        let base = self.program.parts.iter().sum();
        self.program.parts.push(len);
        base
    }

    /// Appends constant data; returns its offset in the weight vector.
    pub fn constants(&mut self, data: &[f32]) -> usize {
        let base = self.program.weights_len();
        self.program.consts.extend_from_slice(data);
        base
    }

    /// A new region `width` floats per sample; returns its index.
    pub fn region(&mut self, width: usize) -> usize {
        self.program.regions.push(width);
        self.program.regions.len() - 1
    }

    /// Appends an operation.
    pub fn push(&mut self, op: Op) -> &mut Self {
        self.program.ops.push(op);
        self
    }

    /// The finished program with `out_width` outputs per sample.
    ///
    /// # Errors
    /// [`ComputeError::Program`] if an operation does not fit (see [`Program::validate`]).
    pub fn finish(mut self, out_width: usize) -> Result<Program, ComputeError> {
        self.program.out_width = out_width;
        self.program.validate()?;
        Ok(self.program)
    }
}

/// A copy of `layer` with its offset moved by `base` (its part's place in the weights).
pub fn shifted_linear(layer: &Linear, base: usize) -> Linear {
    Linear {
        offset: layer.offset + base,
        ..layer.clone()
    }
}

/// A copy of `layer` with its offset moved by `base`.
pub fn shifted_conv(layer: &Conv2d, base: usize) -> Conv2d {
    Conv2d {
        offset: layer.offset + base,
        ..layer.clone()
    }
}

/// A copy of `layer` with its offset moved by `base`.
pub fn shifted_norm(layer: &LayerNorm, base: usize) -> LayerNorm {
    LayerNorm {
        offset: layer.offset + base,
        ..layer.clone()
    }
}
