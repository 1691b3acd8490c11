// Fully connected layer y = x·Wᵀ + b, weight [out, in] row-major then bias [out] (PyTorch's
// layout, as `nn::Linear`), fused with the activation `op.act` (none, ReLU, tanh or a head).
// One workgroup per (block of WG outputs, sample); the input row is staged through workgroup
// memory in tiles of WG so each element is read from the arena once per workgroup.
var<workgroup> tile: array<f32, WG>;

@compute @workgroup_size(WG)
fn linear(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
) {
    let o = wid.x * WG + lid.x;
    let n = wid.y;
    // `n` is uniform across the workgroup (the barriers below need uniform control flow).
    if (n >= op.batch) {
        return;
    }
    let x0 = op.src + n * op.src_stride;
    let wrow = op.w_off + min(o, op.out_dim - 1u) * op.in_dim;
    var acc = 0.0;
    for (var t = 0u; t < op.in_dim; t += WG) {
        let j = t + lid.x;
        tile[lid.x] = select(0.0, arena[x0 + min(j, op.in_dim - 1u)], j < op.in_dim);
        workgroupBarrier();
        let len = min(WG, op.in_dim - t);
        for (var kk = 0u; kk < len; kk++) {
            acc += weights[wrow + t + kk] * tile[kk];
        }
        workgroupBarrier();
    }
    if (o < op.out_dim) {
        acc += weights[op.w_off + op.out_dim * op.in_dim + o];
        arena[op.dst + n * op.dst_stride + o] = activate(acc, op.act);
    }
}
