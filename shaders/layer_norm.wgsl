// LayerNorm over the last dimension with gain [dim] then bias [dim] at op.w_off (PyTorch:
// biased variance, eps op.f0), fused with the activation `op.act` (the SAC trunk's tanh).
// One invocation per sample; two passes (mean, then variance) as the CPU reference does.
@compute @workgroup_size(WG)
fn layer_norm(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = gid.x;
    if (n >= op.batch) {
        return;
    }
    let d = op.in_dim;
    let x0 = op.src + n * op.src_stride;
    var mean = 0.0;
    for (var i = 0u; i < d; i++) {
        mean += arena[x0 + i];
    }
    mean /= f32(d);
    var var_ = 0.0;
    for (var i = 0u; i < d; i++) {
        let c = arena[x0 + i] - mean;
        var_ += c * c;
    }
    var_ /= f32(d);
    let rstd = 1.0 / sqrt(var_ + op.f0);
    let y0 = op.dst + n * op.dst_stride;
    for (var i = 0u; i < d; i++) {
        let xhat = (arena[x0 + i] - mean) * rstd;
        let y = xhat * weights[op.w_off + i] + weights[op.w_off + d + i];
        arena[y0 + i] = activate(y, op.act);
    }
}
