//! The WGSL lowering of a [`Tape`]: one pipeline per operation kind ([`TrainKernel`]), the
//! state of `K` seeds and their replays resident in two storage buffers, each operation's
//! parameters fixed in one uniform buffer when the tape is built. A step is one submission
//! of every dispatch; the host's writes between steps (the upload region, a replay row) are
//! queued before it, so nothing is read back until asked.

use super::gpu::{Opened, entry, open_device, storage_entry, take_error, uniform_entry};
use super::program::Act;
use super::shaders::{
    self, GRID_X, LINEAR_TILE, SHADERS, TRAIN_SHADER, TapeParams, TrainKernel, WORKGROUP,
};
use super::tape::{Mat, Tape, TapeOp};
use super::{ComputeError, GpuOptions, TapeRead, TapeRunner};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Runs a [`Tape`] for `K` seeds with WGSL compute shaders.
#[derive(Debug)]
pub struct GpuTape {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    error: Arc<Mutex<Option<String>>>,
    tape: Tape,
    seeds: usize,
    state: wgpu::Buffer,
    replay: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    pipelines: HashMap<TrainKernel, wgpu::ComputePipeline>,
    /// Per operation: its kernel, its uniform slot's offset and its workgroups per seed.
    plan: Vec<(TrainKernel, u32, [u32; 2])>,
}

impl GpuTape {
    /// Acquires a device, uploads `tape`'s parameters and allocates `seeds` zeroed states and
    /// replays.
    ///
    /// # Errors
    /// [`ComputeError::Unavailable`] without a usable adapter; [`ComputeError::Program`] if
    /// the tape does not validate or the seeds' state or replay exceeds a binding.
    pub async fn new(tape: Tape, seeds: usize, options: GpuOptions) -> Result<Self, ComputeError> {
        tape.validate()?;
        let Opened {
            device,
            queue,
            info,
            limits,
            error,
        } = open_device(options).await?;
        let max = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let too_big = |what: &str, floats: usize| ComputeError::Program {
            name: tape.name.clone(),
            reason: format!(
                "{seeds} seeds' {what} ({floats} floats) exceed the adapter's {max}-byte binding"
            ),
        };
        let (state_floats, replay_floats) = (seeds * tape.state_len, seeds * tape.replay_len());
        if 4 * state_floats as u64 > max {
            return Err(too_big("state", state_floats));
        }
        if 4 * replay_floats as u64 > max {
            return Err(too_big("replay", replay_floats));
        }
        let storage = |label, floats: usize, extra| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (4 * floats as u64).max(16).next_multiple_of(16),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra,
                mapped_at_creation: false,
            })
        };
        let state = storage("tape state", state_floats, wgpu::BufferUsages::COPY_SRC);
        let replay = storage("tape replay", replay_floats, wgpu::BufferUsages::empty());
        let align = u64::from(limits.min_uniform_buffer_offset_alignment)
            .max(std::mem::size_of::<TapeParams>() as u64);
        let dispatches: Vec<_> = tape.ops.iter().flat_map(lower_all).collect();
        let mut bytes = vec![0u8; (align as usize) * dispatches.len().max(1)];
        let mut plan = Vec::with_capacity(dispatches.len());
        for (i, (kernel, mut params, groups)) in dispatches.into_iter().enumerate() {
            params.seed_stride = tape.state_len as u32;
            params.replay_stride = tape.replay_len() as u32;
            params.active_at = tape.active.map_or(0, |a| a as u32 + 1);
            let at = i * align as usize;
            bytes[at..at + std::mem::size_of::<TapeParams>()]
                .copy_from_slice(bytemuck::bytes_of(&params));
            plan.push((kernel, at as u32, groups));
        }
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tape params"),
            size: bytes.len() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        queue.write_buffer(&uniforms, 0, &bytes);
        let layout = bind_group_layout(&device);
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tape"),
            layout: &layout,
            entries: &[
                entry(0, state.as_entire_binding()),
                entry(1, replay.as_entire_binding()),
                entry(
                    2,
                    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &uniforms,
                        offset: 0,
                        size: wgpu::BufferSize::new(std::mem::size_of::<TapeParams>() as u64),
                    }),
                ),
            ],
        });
        let pipelines = pipelines(&device, &layout);
        let gpu = Self {
            device,
            queue,
            info,
            error,
            tape,
            seeds,
            state,
            replay,
            bind_group,
            pipelines,
            plan,
        };
        take_error(&gpu.error)?;
        Ok(gpu)
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Records `steps` steps in one submission (no writes between them).
    ///
    /// # Errors
    /// A [`ComputeError::Gpu`] from the device.
    pub fn run_steps(&mut self, steps: usize) -> Result<(), ComputeError> {
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("tape"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("tape"),
                timestamp_writes: None,
            });
            for _ in 0..steps {
                for &(kernel, slot, [x, y]) in &self.plan {
                    pass.set_pipeline(&self.pipelines[&kernel]);
                    pass.set_bind_group(0, &self.bind_group, &[slot]);
                    pass.dispatch_workgroups(x, y, self.seeds as u32);
                }
            }
        }
        self.queue.submit([encoder.finish()]);
        take_error(&self.error)
    }
}

impl TapeRunner for GpuTape {
    fn name(&self) -> String {
        let i = &self.info;
        // A browser's WebGPU names no adapter or driver (fingerprinting).
        if i.name.is_empty() && i.driver.is_empty() {
            return format!(
                "gpu: an unnamed adapter ({:?}, {:?})",
                i.backend, i.device_type
            );
        }
        format!(
            "gpu: {} ({:?}, {:?}, driver {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }

    fn tape(&self) -> &Tape {
        &self.tape
    }

    fn seeds(&self) -> usize {
        self.seeds
    }

    fn write_state(&mut self, seed: usize, offset: usize, data: &[f32]) {
        assert!(seed < self.seeds && offset + data.len() <= self.tape.state_len);
        let at = 4 * (seed * self.tape.state_len + offset) as u64;
        self.queue
            .write_buffer(&self.state, at, bytemuck::cast_slice(data));
    }

    fn write_replay(&mut self, seed: usize, row: usize, data: &[f32]) {
        let w = self.tape.row.width();
        assert!(seed < self.seeds && row < self.tape.replay_rows && data.len() <= w);
        let at = 4 * (seed * self.tape.replay_len() + row * w) as u64;
        self.queue
            .write_buffer(&self.replay, at, bytemuck::cast_slice(data));
    }

    fn step(&mut self) -> Result<(), ComputeError> {
        self.run_steps(1)
    }

    fn read_state(
        &mut self,
        seed: usize,
        offset: usize,
        len: usize,
    ) -> Result<Vec<f32>, ComputeError> {
        let read = self.start_read(seed, offset, len);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| ComputeError::Gpu(format!("wait failed: {e}")))?;
        self.try_finish(&read)
            .unwrap_or(Err(ComputeError::NotReady))
    }

    fn begin_read(&mut self, seed: usize, offset: usize, len: usize) -> TapeRead {
        TapeRead::pending(Box::new(self.start_read(seed, offset, len)))
    }

    fn poll_read(&mut self, read: &mut TapeRead) -> Option<Result<Vec<f32>, ComputeError>> {
        let pending = read.pending_handle()?.downcast_ref::<PendingRead>();
        let Some(pending) = pending else {
            return Some(Err(ComputeError::Gpu("a read of another runner".into())));
        };
        let result = self.try_finish(pending)?;
        read.pending = None;
        Some(result)
    }
}

/// A readback started by [`GpuTape::start_read`]; finish it with [`GpuTape::try_finish`].
#[derive(Debug)]
pub struct PendingRead {
    staging: wgpu::Buffer,
    len: usize,
    done: Arc<Mutex<Option<Result<(), String>>>>,
}

impl GpuTape {
    /// Starts reading `len` floats of seed `seed`'s state from `offset`, after every step
    /// submitted so far; never blocks (what the browser needs: finish it from a later turn
    /// of its event loop).
    ///
    /// # Panics
    /// If the range leaves the state or `seed` is out of range.
    pub fn start_read(&self, seed: usize, offset: usize, len: usize) -> PendingRead {
        assert!(seed < self.seeds && offset + len <= self.tape.state_len);
        let bytes = (4 * len as u64).max(4);
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tape readback"),
            size: bytes.next_multiple_of(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("read"),
            });
        let at = 4 * (seed * self.tape.state_len + offset) as u64;
        encoder.copy_buffer_to_buffer(&self.state, at, &staging, 0, 4 * len as u64);
        self.queue.submit([encoder.finish()]);
        let done = Arc::new(Mutex::new(None));
        {
            let done = Arc::clone(&done);
            staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                if let Ok(mut d) = done.lock() {
                    *d = Some(r.map_err(|e| e.to_string()));
                }
            });
        }
        PendingRead { staging, len, done }
    }

    /// The floats of `read`, if the device has delivered them; never blocks.
    pub fn try_finish(&self, read: &PendingRead) -> Option<Result<Vec<f32>, ComputeError>> {
        let _ = self.device.poll(wgpu::PollType::Poll);
        if let Err(e) = take_error(&self.error) {
            return Some(Err(e));
        }
        let state = read.done.lock().ok()?.clone()?;
        Some(match state {
            Err(e) => Err(ComputeError::Gpu(format!("readback: {e}"))),
            Ok(()) => {
                let out = match read.staging.get_mapped_range(..) {
                    Ok(view) => Ok(bytemuck::cast_slice::<u8, f32>(&view)[..read.len].to_vec()),
                    Err(e) => Err(ComputeError::Gpu(format!("mapped range: {e}"))),
                };
                read.staging.unmap();
                out
            }
        })
    }
}

/// Every training pipeline, compiled from one module.
fn pipelines(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
) -> HashMap<TrainKernel, wgpu::ComputePipeline> {
    let file = &SHADERS[TRAIN_SHADER];
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(file.file),
        source: wgpu::ShaderSource::Wgsl(shaders::full_source(file).into()),
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("tape"),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    TrainKernel::ALL
        .iter()
        .map(|&k| {
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(k.entry_point()),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(k.entry_point()),
                compilation_options: Default::default(),
                cache: None,
            });
            (k, pipeline)
        })
        .collect()
}

fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("tape"),
        entries: &[
            storage_entry(0, false),
            storage_entry(1, true),
            uniform_entry(2, std::mem::size_of::<TapeParams>()),
        ],
    })
}

fn u(x: usize) -> u32 {
    x as u32
}

/// Workgroups covering `n` invocations along x.
fn groups(n: usize) -> u32 {
    u(n.max(1)).div_ceil(WORKGROUP)
}

/// The 2-D grid of `n` elements for `adam` and `polyak` (`GRID_X` per row).
fn grid(n: usize) -> [u32; 2] {
    let n = u(n.max(1));
    [n.min(GRID_X).div_ceil(WORKGROUP), n.div_ceil(GRID_X)]
}

/// The dispatches of `op`: one, or two for the LayerNorm backward (input gradient, then
/// the gain and bias gradients).
fn lower_all(op: &TapeOp) -> Vec<(TrainKernel, TapeParams, [u32; 2])> {
    let TapeOp::LayerNormBackward {
        rows,
        dim,
        xhat,
        rstd,
        dy,
        gamma,
        dgamma,
        dx,
    } = *op
    else {
        return vec![lower(op)];
    };
    let base = TapeParams {
        m: u(rows),
        n: u(dim),
        a: u(xhat),
        c: u(dy),
        ..TapeParams::default()
    };
    let dx = TapeParams {
        b: u(rstd),
        d: u(gamma),
        e: u(dx),
        ..base
    };
    let dparams = TapeParams {
        f: u(dgamma),
        ..base
    };
    vec![
        (TrainKernel::LayerNormDx, dx, [groups(rows), 1]),
        (TrainKernel::LayerNormDparams, dparams, [groups(dim), 1]),
    ]
}

/// The kernel, its parameters and its workgroups per seed for `op` (one dispatch).
fn lower(op: &TapeOp) -> (TrainKernel, TapeParams, [u32; 2]) {
    let mut p = TapeParams::default();
    let mat_a = |p: &mut TapeParams, m: Mat| {
        (p.a, p.a_rs, p.a_cs) = (u(m.off), u(m.rs), u(m.cs));
    };
    let mat_b = |p: &mut TapeParams, m: Mat| {
        (p.b, p.b_rs, p.b_cs) = (u(m.off), u(m.rs), u(m.cs));
    };
    match *op {
        TapeOp::Gemm {
            m,
            n,
            k,
            a,
            b,
            c,
            bias,
            act,
            accumulate,
        } => {
            (p.m, p.n, p.k, p.c) = (u(m), u(n), u(k), u(c));
            mat_a(&mut p, a);
            mat_b(&mut p, b);
            p.d = u(bias.unwrap_or(0));
            p.flags = u32::from(accumulate) | (u32::from(bias.is_some()) << 1);
            p.code = act.code();
            if let Act::ShiftedSigmoid(shift) = act {
                p.f3 = shift;
            }
            let t = LINEAR_TILE;
            (TrainKernel::Gemm, p, [u(n).div_ceil(t), u(m).div_ceil(t)])
        }
        TapeOp::ColSum {
            src,
            rows,
            cols,
            dst,
        } => {
            (p.m, p.n, p.c) = (u(rows), u(cols), u(dst));
            mat_a(&mut p, src);
            (TrainKernel::ColSum, p, [groups(cols), 1])
        }
        TapeOp::LayerNorm {
            rows,
            dim,
            x,
            gamma,
            y,
            xhat,
            rstd,
            eps,
            act,
        } => {
            (p.m, p.n, p.a, p.b, p.c, p.d, p.e) =
                (u(rows), u(dim), u(x), u(gamma), u(y), u(xhat), u(rstd));
            (p.f0, p.code) = (eps, act.code());
            (TrainKernel::LayerNorm, p, [groups(rows), 1])
        }
        TapeOp::LayerNormBackward { .. } => {
            unreachable!("lowered to two dispatches by lower_all")
        }
        TapeOp::Map {
            f,
            rows,
            cols,
            a,
            b,
            dst,
        } => {
            (p.m, p.n) = (u(rows), u(cols));
            mat_a(&mut p, a);
            mat_b(&mut p, b);
            (p.c, p.d, p.e) = (u(dst.off), u(dst.rs), u(dst.cs));
            p.code = f.code();
            (p.f0, p.f1) = f.constants();
            (TrainKernel::Map, p, [groups(cols), u(rows)])
        }
        TapeOp::Sample {
            rows,
            k,
            mean,
            log_std,
            eps,
            action,
            log_prob,
        } => {
            (p.m, p.n, p.a, p.b, p.c, p.d, p.e) = (
                u(rows),
                u(k),
                u(mean),
                u(log_std),
                u(eps),
                u(action),
                u(log_prob),
            );
            (TrainKernel::Sample, p, [groups(rows), 1])
        }
        TapeOp::SampleBackward {
            rows,
            k,
            log_std,
            eps,
            action,
            daction,
            dlog_prob,
            scale,
            dmean,
            dlog_std,
        } => {
            (p.m, p.n, p.a, p.b, p.c, p.d) =
                (u(rows), u(k), u(log_std), u(eps), u(action), u(daction));
            (p.e, p.f, p.g, p.f0) = (u(dlog_prob), u(dmean), u(dlog_std), scale);
            (TrainKernel::SampleBackward, p, [groups(rows * k), 1])
        }
        TapeOp::MinHeads {
            rows,
            heads,
            values,
            dst,
        } => {
            (p.m, p.n, p.a, p.c) = (u(rows), u(heads), u(values), u(dst));
            (TrainKernel::MinHeads, p, [groups(rows), 1])
        }
        TapeOp::MinBackward {
            rows,
            heads,
            values,
            dmin,
            dvalues,
        } => {
            (p.m, p.n, p.a, p.c, p.f0) = (u(rows), u(heads), u(values), u(dvalues), dmin);
            (TrainKernel::MinBackward, p, [groups(rows), 1])
        }
        TapeOp::QTarget {
            rows,
            min,
            log_prob,
            reward,
            done,
            alpha,
            scale,
            gamma,
            dst,
        } => {
            (p.m, p.a, p.b, p.c, p.d, p.e, p.f) = (
                u(rows),
                u(min),
                u(log_prob),
                u(dst),
                u(reward),
                u(done),
                u(alpha),
            );
            (p.f0, p.f1) = (scale, gamma);
            (TrainKernel::QTarget, p, [groups(rows), 1])
        }
        TapeOp::SuccessTarget {
            rows,
            min,
            term,
            gamma,
            dst,
        } => {
            (p.m, p.a, p.b, p.c, p.f1) = (u(rows), u(min), u(term), u(dst), gamma);
            (TrainKernel::SuccessTarget, p, [groups(rows), 1])
        }
        TapeOp::Mse {
            rows,
            heads,
            values,
            target,
            weight,
            dvalues,
            loss,
        } => {
            (p.m, p.n, p.a, p.b, p.c, p.d) =
                (u(rows), u(heads), u(values), u(target), u(dvalues), u(loss));
            p.f0 = weight;
            (TrainKernel::Mse, p, [groups(rows * heads), 1])
        }
        TapeOp::PolicyLoss {
            rows,
            log_prob,
            min,
            alpha,
            loss,
        } => {
            (p.m, p.a, p.b, p.c, p.d) = (u(rows), u(log_prob), u(min), u(alpha), u(loss));
            (TrainKernel::PolicyLoss, p, [1, 1])
        }
        TapeOp::AlphaStep {
            rows,
            log_prob,
            target_entropy,
            log_alpha,
            alpha,
            hyper,
            betas,
            mean_log_prob,
        } => {
            (p.m, p.a, p.b, p.c, p.d, p.e) = (
                u(rows),
                u(log_prob),
                u(log_alpha),
                u(hyper),
                u(alpha),
                u(mean_log_prob),
            );
            [p.f0, p.f1, p.f2] = betas;
            p.f3 = target_entropy;
            (TrainKernel::AlphaStep, p, [1, 1])
        }
        TapeOp::Adam {
            n,
            params,
            grads,
            m,
            v,
            hyper,
            betas,
        } => {
            (p.n, p.a, p.b, p.c, p.d, p.e) = (u(n), u(params), u(grads), u(m), u(v), u(hyper));
            [p.f0, p.f1, p.f2] = betas;
            (TrainKernel::Adam, p, grid(n))
        }
        TapeOp::Polyak {
            n,
            target,
            online,
            tau,
        } => {
            (p.n, p.a, p.b, p.f0) = (u(n), u(target), u(online), tau);
            (TrainKernel::Polyak, p, grid(n))
        }
        TapeOp::Gather {
            rows,
            row,
            indices,
            trunc_as_terminal,
            x,
            next_x,
            action,
            reward,
            term,
            done,
        } => {
            (p.m, p.n, p.k, p.a_rs, p.a_cs) = (
                u(rows),
                u(row.obs),
                u(row.goal),
                u(row.action),
                u(row.width()),
            );
            (p.a, p.b, p.c, p.d, p.e, p.f, p.g) = (
                u(indices),
                u(x),
                u(next_x),
                u(action),
                u(reward),
                u(term),
                u(done),
            );
            p.flags = u32::from(trunc_as_terminal);
            (TrainKernel::Gather, p, [groups(rows), 1])
        }
    }
}
