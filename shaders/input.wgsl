// Network inputs: per-sample data from `inputs` into the arena.
// The prelude (generated from Rust, `compute::shaders::prelude`) declares `WG`, `Op`, the
// bindings and `activate`.

// 4rooms maps from cell indices: per sample two words (agent cell, goal cell; an agent cell of
// NO_CELL leaves channel 0 empty). Channel 1 is the wall map, read from `weights[op.w_off..]`.
// One invocation per (map element, sample): x = element of the 3×cells input, y = sample.
@compute @workgroup_size(WG)
fn encode_grid(@builtin(global_invocation_id) gid: vec3<u32>) {
    let cells = op.in_dim;
    let i = gid.x;
    let n = gid.y;
    if (i >= 3u * cells || n >= op.batch) {
        return;
    }
    let word = op.in_base + 2u * (op.sample0 + n);
    let agent = inputs[word];
    let goal = inputs[word + 1u];
    let channel = i / cells;
    let k = i % cells;
    var v = 0.0;
    if (channel == 0u) {
        v = select(0.0, 1.0, agent != NO_CELL && k == agent);
    } else if (channel == 1u) {
        v = weights[op.w_off + k];
    } else {
        v = select(0.0, 1.0, k == goal);
    }
    arena[op.dst + n * op.dst_stride + i] = v;
}

// Dense float inputs (`in_dim` words per sample, the f32 bits) into a region.
@compute @workgroup_size(WG)
fn load_dense(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let n = gid.y;
    if (i >= op.in_dim || n >= op.batch) {
        return;
    }
    let v = bitcast<f32>(inputs[op.in_base + (op.sample0 + n) * op.in_dim + i]);
    arena[op.dst + n * op.dst_stride + i] = v;
}
