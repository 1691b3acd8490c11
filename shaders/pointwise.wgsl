// Element-wise work on `in_dim` columns per sample: `map` copies a (strided) slice through
// the activation `op.act` (identity for the concatenation of an action after a trunk);
// `store` writes a slice into the output buffer at row `sample0 + n`, column `op.aux`.
@compute @workgroup_size(WG)
fn map(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let n = gid.y;
    if (i >= op.in_dim || n >= op.batch) {
        return;
    }
    let v = arena[op.src + n * op.src_stride + i];
    arena[op.dst + n * op.dst_stride + i] = activate(v, op.act);
}

@compute @workgroup_size(WG)
fn store(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let n = gid.y;
    if (i >= op.in_dim || n >= op.batch) {
        return;
    }
    let row = op.in_base + (op.sample0 + n) * op.dst_stride;
    outputs[row + op.aux + i] = arena[op.src + n * op.src_stride + i];
}
