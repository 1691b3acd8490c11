//! The wgpu evaluator: one compute pipeline per operation kind ([`Kernel`]), a shared
//! bind-group layout (weights, arena, per-dispatch parameters, inputs, outputs), every job
//! of a call in one submission with one readback.
//!
//! Parameter vectors are uploaded once per content (a hash of the floats keys a small
//! cache), so a network is re-uploaded exactly when its parameters change. Batches are cut
//! into chunks whose arena fits the adapter's storage-binding limit; each dispatch reads
//! its parameters from a 256-byte-aligned slot of one uniform buffer (dynamic offsets).

use super::program::{InputKind, Op, Program, Slice};
use super::shaders::{
    self, CONV_CHANNELS, Kernel, LINEAR_ROWS_MAX, LINEAR_TILE, OpParams, WORKGROUP,
};
use super::{ComputeError, GpuOptions, Input, Job, QEvaluator};
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

/// Distinct parameter vectors kept on the GPU (two agents × Q and success nets, twice over).
const WEIGHT_CACHE: usize = 16;

/// Most samples per chunk (the dispatch grid's y/z dimension).
const MAX_CHUNK: usize = 65_535;

/// A grow-only GPU buffer.
#[derive(Debug, Default)]
struct Slot {
    buffer: Option<wgpu::Buffer>,
}

impl Slot {
    fn get(
        &mut self,
        device: &wgpu::Device,
        label: &str,
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> &wgpu::Buffer {
        let size = size.max(16).next_multiple_of(16);
        if self.buffer.as_ref().is_none_or(|b| b.size() < size) {
            self.buffer = Some(device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.next_power_of_two(),
                usage,
                mapped_at_creation: false,
            }));
        }
        self.buffer.as_ref().unwrap_or_else(|| unreachable!())
    }
}

/// A readback in flight.
#[derive(Debug)]
struct Pending {
    /// Output floats per job.
    lens: Vec<usize>,
    /// Set by the map callback.
    done: Arc<Mutex<Option<Result<(), String>>>>,
}

/// Evaluates [`Program`]s with WGSL compute shaders.
#[derive(Debug)]
pub struct GpuEvaluator {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    layout: wgpu::BindGroupLayout,
    pipelines: HashMap<Kernel, wgpu::ComputePipeline>,
    weights: Vec<(u64, wgpu::Buffer)>,
    arena: Slot,
    uniforms: Slot,
    inputs: Slot,
    outputs: Slot,
    staging: Slot,
    max_binding: u64,
    uniform_align: u64,
    chunk_limit: usize,
    error: Arc<Mutex<Option<String>>>,
    pending: Option<Pending>,
}

impl GpuEvaluator {
    /// Acquires an adapter and a device and builds every pipeline.
    ///
    /// # Errors
    /// [`ComputeError::Unavailable`] when no adapter (or only a software one, unless
    /// allowed) exists, it lacks compute shaders, or device creation fails.
    pub async fn new(options: GpuOptions) -> Result<Self, ComputeError> {
        let Opened {
            device,
            queue,
            info,
            limits,
            error,
        } = open_device(options).await?;
        let layout = bind_group_layout(&device);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("risc compute"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let mut modules = HashMap::new();
        let mut pipelines = HashMap::new();
        for kernel in Kernel::ALL {
            let (file, entry) = kernel.source();
            let module = modules.entry(file.file).or_insert_with(|| {
                device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(file.file),
                    source: wgpu::ShaderSource::Wgsl(shaders::full_source(file).into()),
                })
            });
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pipeline_layout),
                module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            });
            pipelines.insert(kernel, pipeline);
        }
        let gpu = Self {
            device,
            queue,
            info,
            layout,
            pipelines,
            weights: Vec::new(),
            arena: Slot::default(),
            uniforms: Slot::default(),
            inputs: Slot::default(),
            outputs: Slot::default(),
            staging: Slot::default(),
            max_binding: limits
                .max_storage_buffer_binding_size
                .min(limits.max_buffer_size),
            uniform_align: u64::from(limits.min_uniform_buffer_offset_alignment),
            chunk_limit: options.chunk_limit.unwrap_or(MAX_CHUNK).clamp(1, MAX_CHUNK),
            error,
            pending: None,
        };
        gpu.check_error()?;
        Ok(gpu)
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    fn check_error(&self) -> Result<(), ComputeError> {
        take_error(&self.error)
    }

    /// The weight buffer holding `data`, uploading it if it is not cached.
    fn weights_buffer(&mut self, data: &[f32]) -> wgpu::Buffer {
        let mut h = std::hash::DefaultHasher::new();
        data.len().hash(&mut h);
        bytemuck::cast_slice::<f32, u8>(data).hash(&mut h);
        let key = h.finish();
        if let Some(i) = self.weights.iter().position(|(k, _)| *k == key) {
            let entry = self.weights.remove(i);
            let buffer = entry.1.clone();
            self.weights.push(entry);
            return buffer;
        }
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("weights"),
            size: (4 * data.len() as u64).max(16).next_multiple_of(16),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.queue
            .write_buffer(&buffer, 0, bytemuck::cast_slice(data));
        if self.weights.len() == WEIGHT_CACHE {
            self.weights.remove(0);
        }
        self.weights.push((key, buffer.clone()));
        buffer
    }

    /// Samples per chunk for `p`: the arena of one chunk fits one storage binding.
    fn chunk(&self, p: &Program) -> usize {
        let per = 4 * p.arena_per_sample().max(1) as u64;
        ((self.max_binding / per) as usize).clamp(1, self.chunk_limit)
    }

    /// Records and submits `jobs`; the result is fetched by [`GpuEvaluator::try_collect`].
    ///
    /// # Errors
    /// [`ComputeError::NotReady`] while a previous result is still pending; input or
    /// weight mismatches; device errors.
    pub fn submit(&mut self, jobs: &[Job<'_>]) -> Result<(), ComputeError> {
        if self.pending.is_some() {
            return Err(ComputeError::NotReady);
        }
        let sizes = self.sizes(jobs)?;
        let buffers = self.buffers(jobs, &sizes);
        let plan = self.dispatch_plan(jobs, &sizes);
        let uniforms = self
            .uniforms
            .get(
                &self.device.clone(),
                "op params",
                plan.params.len() as u64,
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            )
            .clone();
        self.queue.write_buffer(&uniforms, 0, &plan.params);
        let groups = jobs
            .iter()
            .map(|job| self.bind_group(job, &buffers, &uniforms))
            .collect::<Result<Vec<_>, _>>()?;
        self.encode(&plan, &groups, &buffers, sizes.out_floats);
        let done = read_back(&buffers.staging, 4 * sizes.out_floats as u64);
        self.check_error()?;
        self.pending = Some(Pending {
            lens: jobs
                .iter()
                .zip(&sizes.samples)
                .map(|(job, n)| n * job.program.out_width)
                .collect(),
            done,
        });
        Ok(())
    }

    /// Checks every job and lays the batch out: samples, input and output bases, the arena
    /// of the largest chunk, and the number of dispatches.
    ///
    /// # Errors
    /// Input or weight mismatches; inputs or outputs over the adapter's binding limit.
    fn sizes(&self, jobs: &[Job<'_>]) -> Result<Sizes, ComputeError> {
        let mut z = Sizes::default();
        for job in jobs {
            job.program.check_parts(job.weights)?;
            let n = job.input.samples(job.program)?;
            let chunk = self.chunk(job.program).min(n.max(1));
            z.samples.push(n);
            z.chunks.push(chunk);
            z.in_base.push(z.in_words);
            z.out_base.push(z.out_floats);
            z.in_words += n * job.program.input_words();
            z.out_floats += n * job.program.out_width;
            z.arena_floats = z.arena_floats.max(chunk * job.program.arena_per_sample());
            z.n_slots += n.div_ceil(chunk) * job.program.ops.len();
        }
        for (what, floats) in [("the input", z.in_words), ("the output", z.out_floats)] {
            if 4 * floats as u64 > self.max_binding {
                return Err(ComputeError::Gpu(format!(
                    "{what} of {floats} floats exceeds the adapter's {} byte binding limit",
                    self.max_binding
                )));
            }
        }
        Ok(z)
    }

    /// The batch's buffers (grown as needed, reused otherwise), with every job's inputs
    /// written, concatenated (grid cells as words, dense floats as their bits).
    fn buffers(&mut self, jobs: &[Job<'_>], sizes: &Sizes) -> Buffers {
        let mut words: Vec<u32> = Vec::with_capacity(sizes.in_words);
        for job in jobs {
            match job.input {
                Input::Grid(cells) => words.extend(cells.iter().flatten()),
                Input::Dense(x) => words.extend(x.iter().map(|v| v.to_bits())),
            }
        }
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let dev = self.device.clone();
        let inputs = self
            .inputs
            .get(&dev, "inputs", 4 * sizes.in_words as u64, storage)
            .clone();
        if !words.is_empty() {
            self.queue
                .write_buffer(&inputs, 0, bytemuck::cast_slice(&words));
        }
        let arena_bytes = 4 * sizes.arena_floats as u64;
        let arena = self
            .arena
            .get(&dev, "arena", arena_bytes, wgpu::BufferUsages::STORAGE)
            .clone();
        let out_bytes = 4 * sizes.out_floats as u64;
        let out_usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        let outputs = self
            .outputs
            .get(&dev, "outputs", out_bytes, out_usage)
            .clone();
        let read_usage = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
        let staging = self
            .staging
            .get(&dev, "readback", out_bytes, read_usage)
            .clone();
        Buffers {
            inputs,
            arena,
            outputs,
            staging,
        }
    }

    /// Every dispatch of the batch (job, kernel, grid, parameter slot) and the parameters,
    /// one aligned uniform slot each: per job, per chunk of samples, per op.
    fn dispatch_plan(&self, jobs: &[Job<'_>], sizes: &Sizes) -> DispatchPlan {
        let align = self
            .uniform_align
            .max(std::mem::size_of::<OpParams>() as u64) as usize;
        let mut params = vec![0u8; (sizes.n_slots.max(1)) * align];
        let mut dispatches = Vec::with_capacity(sizes.n_slots);
        for (j, job) in jobs.iter().enumerate() {
            let p = job.program;
            let n = sizes.samples[j];
            let chunk = sizes.chunks[j];
            for start in (0..n).step_by(chunk) {
                let b = chunk.min(n - start);
                for op in &p.ops {
                    let (kernel, mut op_params, grid) = lower(p, op, b);
                    op_params.batch = b as u32;
                    op_params.sample0 = start as u32;
                    op_params.in_base = if matches!(op, Op::Store { .. }) {
                        sizes.out_base[j] as u32
                    } else {
                        sizes.in_base[j] as u32
                    };
                    let slot = dispatches.len();
                    params[slot * align..slot * align + std::mem::size_of::<OpParams>()]
                        .copy_from_slice(bytemuck::bytes_of(&op_params));
                    dispatches.push((j, kernel, grid, slot));
                }
            }
        }
        DispatchPlan {
            align,
            params,
            dispatches,
        }
    }

    /// The bind group of one job: its weights, the shared arena, inputs and outputs, and
    /// one parameter slot of `uniforms` (offset per dispatch).
    ///
    /// # Errors
    /// Weights that do not fit the job's program.
    fn bind_group(
        &mut self,
        job: &Job<'_>,
        buffers: &Buffers,
        uniforms: &wgpu::Buffer,
    ) -> Result<wgpu::BindGroup, ComputeError> {
        let w = job.program.weights(job.weights)?;
        let wbuf = self.weights_buffer(&w);
        Ok(self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&job.program.name),
            layout: &self.layout,
            entries: &[
                entry(0, wbuf.as_entire_binding()),
                entry(1, buffers.arena.as_entire_binding()),
                entry(
                    2,
                    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: uniforms,
                        offset: 0,
                        size: wgpu::BufferSize::new(std::mem::size_of::<OpParams>() as u64),
                    }),
                ),
                entry(3, buffers.inputs.as_entire_binding()),
                entry(4, buffers.outputs.as_entire_binding()),
            ],
        }))
    }

    /// Records the plan's dispatches in one compute pass, then the copy of the outputs to
    /// the readback buffer, and submits them.
    fn encode(
        &self,
        plan: &DispatchPlan,
        groups: &[wgpu::BindGroup],
        buffers: &Buffers,
        out_floats: usize,
    ) {
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("risc evaluate"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("risc evaluate"),
                timestamp_writes: None,
            });
            for &(j, kernel, [x, y, z], slot) in &plan.dispatches {
                pass.set_pipeline(&self.pipelines[&kernel]);
                pass.set_bind_group(0, &groups[j], &[(slot * plan.align) as u32]);
                pass.dispatch_workgroups(x, y, z);
            }
        }
        let out_bytes = 4 * out_floats as u64;
        if out_bytes > 0 {
            encoder.copy_buffer_to_buffer(&buffers.outputs, 0, &buffers.staging, 0, out_bytes);
        }
        self.queue.submit([encoder.finish()]);
    }

    /// The result of the last [`GpuEvaluator::submit`] if the GPU has finished; never
    /// blocks (natively it polls the device once).
    pub fn try_collect(&mut self) -> Option<Result<Vec<Vec<f32>>, ComputeError>> {
        let pending = self.pending.as_ref()?;
        if let Err(e) = self.device.poll(wgpu::PollType::Poll) {
            self.pending = None;
            return Some(Err(ComputeError::Gpu(format!("poll failed: {e}"))));
        }
        let state = match pending.done.lock() {
            Ok(mut d) => d.take(),
            Err(_) => Some(Err("map callback poisoned".to_string())),
        };
        let state = state?;
        let pending = self.pending.take()?;
        Some(self.read(pending, state))
    }

    fn read(
        &mut self,
        pending: Pending,
        state: Result<(), String>,
    ) -> Result<Vec<Vec<f32>>, ComputeError> {
        state.map_err(|e| ComputeError::Gpu(format!("readback failed: {e}")))?;
        self.check_error()?;
        let total: usize = pending.lens.iter().sum();
        let mut flat = vec![0.0f32; total];
        if total > 0 {
            let staging = self
                .staging
                .buffer
                .as_ref()
                .ok_or_else(|| ComputeError::Gpu("readback buffer missing".into()))?;
            {
                let view = staging
                    .get_mapped_range(0..4 * total as u64)
                    .map_err(|e| ComputeError::Gpu(format!("mapped range: {e}")))?;
                flat.copy_from_slice(bytemuck::cast_slice(&view));
            }
            staging.unmap();
        }
        let mut out = Vec::with_capacity(pending.lens.len());
        let mut rest = &flat[..];
        for len in pending.lens {
            let (head, tail) = rest.split_at(len);
            out.push(head.to_vec());
            rest = tail;
        }
        Ok(out)
    }

    /// Submits `jobs` and waits for the result (native; in the browser the wait returns at
    /// once and this fails with [`ComputeError::NotReady`]).
    ///
    /// # Errors
    /// As [`GpuEvaluator::submit`], plus readback failures.
    pub fn evaluate_blocking(&mut self, jobs: &[Job<'_>]) -> Result<Vec<Vec<f32>>, ComputeError> {
        self.submit(jobs)?;
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| ComputeError::Gpu(format!("wait failed: {e}")))?;
        self.try_collect().unwrap_or(Err(ComputeError::NotReady))
    }
}

impl QEvaluator for GpuEvaluator {
    fn name(&self) -> String {
        format!(
            "gpu: {} ({:?}, {:?}, driver {} {})",
            self.info.name,
            self.info.backend,
            self.info.device_type,
            self.info.driver,
            self.info.driver_info
        )
    }

    fn evaluate(&mut self, jobs: &[Job<'_>]) -> Result<Vec<Vec<f32>>, ComputeError> {
        self.evaluate_blocking(jobs)
    }

    fn submit(&mut self, jobs: &[Job<'_>]) -> Result<(), ComputeError> {
        GpuEvaluator::submit(self, jobs)
    }

    fn try_collect(&mut self) -> Option<Result<Vec<Vec<f32>>, ComputeError>> {
        GpuEvaluator::try_collect(self)
    }
}

/// How a batch of jobs is laid out (see [`GpuEvaluator::submit`]).
#[derive(Debug, Default)]
struct Sizes {
    /// Samples per job.
    samples: Vec<usize>,
    /// Samples per dispatch chunk, per job.
    chunks: Vec<usize>,
    /// Each job's first input word.
    in_base: Vec<usize>,
    /// Each job's first output float.
    out_base: Vec<usize>,
    /// Input words of all jobs.
    in_words: usize,
    /// Output floats of all jobs.
    out_floats: usize,
    /// Arena floats of the largest chunk.
    arena_floats: usize,
    /// Dispatches (parameter slots).
    n_slots: usize,
}

/// The buffers one batch binds.
struct Buffers {
    inputs: wgpu::Buffer,
    arena: wgpu::Buffer,
    outputs: wgpu::Buffer,
    staging: wgpu::Buffer,
}

/// A batch's dispatches and their parameters.
struct DispatchPlan {
    /// Bytes between parameter slots (the adapter's uniform offset alignment).
    align: usize,
    /// The parameter slots.
    params: Vec<u8>,
    /// (job, kernel, workgroups, parameter slot), in recording order.
    dispatches: Vec<(usize, Kernel, [u32; 3], usize)>,
}

/// Maps the first `bytes` of `staging` for reading once the GPU is done; the flag is set
/// with the mapping's outcome (at once when there is nothing to read).
fn read_back(staging: &wgpu::Buffer, bytes: u64) -> Arc<Mutex<Option<Result<(), String>>>> {
    let done = Arc::new(Mutex::new(None));
    if bytes > 0 {
        let flag = Arc::clone(&done);
        staging.map_async(wgpu::MapMode::Read, 0..bytes, move |r| {
            if let Ok(mut f) = flag.lock() {
                *f = Some(r.map_err(|e| e.to_string()));
            }
        });
    } else if let Ok(mut f) = done.lock() {
        *f = Some(Ok(()));
    }
    done
}

pub(super) fn entry(binding: u32, resource: wgpu::BindingResource<'_>) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource }
}

/// A compute-stage storage binding.
pub(super) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A compute-stage uniform binding of `size` bytes read at dynamic offsets.
pub(super) fn uniform_entry(binding: u32, size: usize) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: true,
            min_binding_size: wgpu::BufferSize::new(size as u64),
        },
        count: None,
    }
}

fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("risc compute"),
        entries: &[
            storage_entry(0, true),
            storage_entry(1, false),
            uniform_entry(2, std::mem::size_of::<OpParams>()),
            storage_entry(3, true),
            storage_entry(4, false),
        ],
    })
}

/// The kernel, its parameters (batch, sample and input bases filled in by the caller) and
/// its workgroup grid for `op` on a chunk of `b` samples.
fn lower(p: &Program, op: &Op, b: usize) -> (Kernel, OpParams, [u32; 3]) {
    let base = |r: usize| p.region_base(r, b) as u32;
    let width = |r: usize| p.regions[r] as u32;
    let at = |s: Slice| {
        let (offset, stride) = p.locate(s, b);
        (offset as u32, stride as u32)
    };
    let groups = |n: usize| (n as u32).div_ceil(WORKGROUP);
    let b32 = b as u32;
    let mut q = OpParams::default();
    match op {
        Op::EncodeGrid { dst, walls } => {
            let InputKind::Grid { side } = p.input else {
                unreachable!("validated")
            };
            q.dst = base(*dst);
            q.dst_stride = width(*dst);
            q.in_dim = (side * side) as u32;
            q.w_off = *walls as u32;
            (Kernel::EncodeGrid, q, [groups(3 * side * side), b32, 1])
        }
        Op::LoadDense { dst } => {
            q.dst = base(*dst);
            q.dst_stride = width(*dst);
            q.in_dim = width(*dst);
            (Kernel::LoadDense, q, [groups(p.regions[*dst]), b32, 1])
        }
        Op::Conv2d {
            src,
            dst,
            layer,
            act,
        } => {
            q.src = base(*src);
            q.src_stride = width(*src);
            q.dst = base(*dst);
            q.dst_stride = width(*dst);
            q.in_dim = layer.in_channels as u32;
            q.out_dim = layer.out_channels as u32;
            q.h = layer.in_h as u32;
            q.w = layer.in_w as u32;
            q.kernel = layer.kernel as u32;
            q.w_off = layer.offset as u32;
            q.act = act.code();
            q.f0 = act.constant();
            let grid = [
                groups(layer.out_h() * layer.out_w()),
                (layer.out_channels as u32).div_ceil(CONV_CHANNELS),
                b32,
            ];
            (Kernel::Conv2d, q, grid)
        }
        Op::Linear {
            src,
            dst,
            layer,
            act,
        } => {
            (q.src, q.src_stride) = at(*src);
            (q.dst, q.dst_stride) = at(*dst);
            q.in_dim = layer.in_dim as u32;
            q.out_dim = layer.out_dim as u32;
            q.w_off = layer.offset as u32;
            q.act = act.code();
            q.f0 = act.constant();
            if b32 <= LINEAR_ROWS_MAX {
                (Kernel::LinearRows, q, [groups(layer.out_dim), b32, 1])
            } else {
                let tiles = |n: usize| (n as u32).div_ceil(LINEAR_TILE);
                (Kernel::Linear, q, [tiles(layer.out_dim), tiles(b), 1])
            }
        }
        Op::LayerNorm {
            src,
            dst,
            layer,
            act,
        } => {
            q.src = base(*src);
            q.src_stride = width(*src);
            (q.dst, q.dst_stride) = at(*dst);
            q.in_dim = layer.dim as u32;
            q.w_off = layer.offset as u32;
            q.act = act.code();
            q.f0 = layer.eps;
            (Kernel::LayerNorm, q, [groups(b), 1, 1])
        }
        Op::Map {
            src,
            dst,
            width: n,
            act,
        } => {
            (q.src, q.src_stride) = at(*src);
            (q.dst, q.dst_stride) = at(*dst);
            q.in_dim = *n as u32;
            q.act = act.code();
            q.f0 = act.constant();
            (Kernel::Map, q, [groups(*n), b32, 1])
        }
        Op::RowMax { src, dst } => {
            q.src = base(*src);
            q.src_stride = width(*src);
            q.in_dim = width(*src);
            (q.dst, q.dst_stride) = at(*dst);
            (Kernel::RowMax, q, [groups(b), 1, 1])
        }
        Op::TwinMin {
            src,
            second,
            dst,
            width: n,
        } => {
            (q.src, q.src_stride) = at(*src);
            q.aux = *second as u32;
            (q.dst, q.dst_stride) = at(*dst);
            q.in_dim = *n as u32;
            (Kernel::TwinMin, q, [groups(*n), b32, 1])
        }
        Op::Store {
            src,
            width: n,
            out_col,
        } => {
            (q.src, q.src_stride) = at(*src);
            q.in_dim = *n as u32;
            q.dst_stride = p.out_width as u32;
            q.aux = *out_col as u32;
            (Kernel::Store, q, [groups(*n), b32, 1])
        }
    }
}

/// A device and what its users keep of the adapter.
#[derive(Debug)]
pub(super) struct Opened {
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    pub(super) info: wgpu::AdapterInfo,
    pub(super) limits: wgpu::Limits,
    /// The first uncaptured device error, if any.
    pub(super) error: Arc<Mutex<Option<String>>>,
}

/// Acquires an adapter as `options` allow and a device with the adapter's limits.
///
/// # Errors
/// [`ComputeError::Unavailable`] when no adapter (or only a software one, unless allowed)
/// exists, it lacks compute shaders, or device creation fails.
pub(super) async fn open_device(options: GpuOptions) -> Result<Opened, ComputeError> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let mut adapter = instance
        .request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        })
        .await;
    if adapter.is_err() && options.allow_software {
        adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                force_fallback_adapter: true,
                ..Default::default()
            })
            .await;
    }
    let adapter = adapter.map_err(|e| ComputeError::Unavailable(format!("no adapter ({e})")))?;
    let info = adapter.get_info();
    if info.device_type == wgpu::DeviceType::Cpu && !options.allow_software {
        return Err(ComputeError::Unavailable(format!(
            "only a software adapter ({} on {:?}), slower than the CPU reference",
            info.name, info.backend
        )));
    }
    let caps = adapter.get_downlevel_capabilities();
    if !caps.flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS) {
        return Err(ComputeError::Unavailable(format!(
            "adapter {} ({:?}) has no compute shaders (WebGL2?)",
            info.name, info.backend
        )));
    }
    let limits = adapter.limits();
    let (device, queue) = adapter
        .request_device(&wgpu::DeviceDescriptor {
            label: Some("risc compute"),
            required_limits: limits.clone(),
            ..Default::default()
        })
        .await
        .map_err(|e| ComputeError::Unavailable(format!("device request failed: {e}")))?;
    let error = Arc::new(Mutex::new(None));
    {
        let error = Arc::clone(&error);
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut slot) = error.lock() {
                slot.get_or_insert_with(|| e.to_string());
            }
        }));
    }
    Ok(Opened {
        device,
        queue,
        info,
        limits,
        error,
    })
}

/// The first uncaptured device error, taken, as an error.
pub(super) fn take_error(error: &Mutex<Option<String>>) -> Result<(), ComputeError> {
    match error.lock() {
        Ok(mut e) => match e.take() {
            Some(msg) => Err(ComputeError::Gpu(msg)),
            None => Ok(()),
        },
        Err(_) => Err(ComputeError::Gpu("error handler poisoned".into())),
    }
}
