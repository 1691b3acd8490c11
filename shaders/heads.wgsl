// Reductions that end a network: `row_max` is max_a Q over `in_dim` actions; `twin_min` is the
// element-wise minimum of two heads (the second `op.aux` floats after the first), as SAC's
// clipped double-Q and the success critic's twin-min. One invocation per sample (and column).
@compute @workgroup_size(WG)
fn row_max(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = gid.x;
    if (n >= op.batch) {
        return;
    }
    let x0 = op.src + n * op.src_stride;
    var m = arena[x0];
    for (var i = 1u; i < op.in_dim; i++) {
        m = max(m, arena[x0 + i]);
    }
    arena[op.dst + n * op.dst_stride] = m;
}

@compute @workgroup_size(WG)
fn twin_min(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let n = gid.y;
    if (i >= op.in_dim || n >= op.batch) {
        return;
    }
    let a = arena[op.src + n * op.src_stride + i];
    let b = arena[op.src + op.aux + n * op.src_stride + i];
    arena[op.dst + n * op.dst_stride + i] = min(a, b);
}
