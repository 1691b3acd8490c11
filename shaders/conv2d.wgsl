// 2-D convolution, stride 1, no padding ("valid"), weight [out_c, in_c, k, k] then bias
// [out_c] (PyTorch's layout, as `nn::Conv2d`), fused with the activation `op.act`.
// Input [batch, in_c, h, w] at op.src, output [batch, out_c, h−k+1, w−k+1] at op.dst.
// One invocation per (output position, output channel, sample).
@compute @workgroup_size(WG)
fn conv2d(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = op.kernel;
    let oh = op.h - k + 1u;
    let ow = op.w - k + 1u;
    let pos = gid.x;
    let oc = gid.y;
    let n = gid.z;
    if (pos >= oh * ow || oc >= op.out_dim || n >= op.batch) {
        return;
    }
    let oy = pos / ow;
    let ox = pos % ow;
    let in_c = op.in_dim;
    let plane = op.h * op.w;
    let x0 = op.src + n * op.src_stride;
    let w0 = op.w_off + oc * in_c * k * k;
    var acc = 0.0;
    for (var c = 0u; c < in_c; c++) {
        for (var ky = 0u; ky < k; ky++) {
            let xrow = x0 + c * plane + (oy + ky) * op.w + ox;
            let wrow = w0 + (c * k + ky) * k;
            for (var kx = 0u; kx < k; kx++) {
                acc += weights[wrow + kx] * arena[xrow + kx];
            }
        }
    }
    acc += weights[op.w_off + op.out_dim * in_c * k * k + oc];
    arena[op.dst + n * op.dst_stride + oc * oh * ow + pos] = activate(acc, op.act);
}
