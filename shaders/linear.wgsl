// Fully connected layer y = x·Wᵀ + b, weight [out, in] row-major then bias [out] (PyTorch's
// layout, as `nn::Linear`), fused with the activation `op.act` (none, ReLU, tanh or a head).
//
// A register-tiled GEMM: each workgroup computes a block of LIN_TILE samples × LIN_TILE
// outputs; its WG = 8 × 8 invocations each hold LIN_REG × LIN_REG accumulators, for samples
// `ty + 8i` and outputs `tx + 8j` (strided, so reads of the staged tiles broadcast and the
// final writes of neighbouring invocations are neighbouring floats), as four 4 × 4 matrices
// that each k step adds an `outer` product to (the prelude's). The input rows and the
// weight rows are staged through workgroup memory LIN_K columns at a time, each element read
// from the arena or the weights once per workgroup, eight neighbouring invocations reading
// eight neighbouring floats. Every output sums its products in input order, then adds the
// bias, as the one-output-per-invocation kernel this replaced did. LIN_TILE (from the
// prelude) is 8·LIN_REG: the 8 × 8 invocations of a WG = 64 workgroup.
const LIN_REG: u32 = 8u;
const LIN_K: u32 = 8u;
// One padding float per staged column keeps the stores of one row off a single bank.
const LIN_PITCH: u32 = 65u;
var<workgroup> xs: array<f32, LIN_K * LIN_PITCH>; // [LIN_K][LIN_PITCH]: input rows, k-major
var<workgroup> ws: array<f32, LIN_K * LIN_PITCH>; // [LIN_K][LIN_PITCH]: weight rows, k-major

// Stages columns t..t+LIN_K of LIN_TILE rows (row r at base + r·stride, `rows` of them
// valid, `width` columns) into `xs` (which = 0) or `ws`, zero outside.
fn stage_rows(which: u32, li: u32, base: u32, stride: u32, rows: u32, width: u32, t: u32) {
    for (var e = li; e < LIN_TILE * LIN_K; e += WG) {
        let r = e / LIN_K;
        let kk = e % LIN_K;
        let ok = r < rows && t + kk < width;
        let at = base + min(r, rows - 1u) * stride + min(t + kk, width - 1u);
        if (which == 0u) {
            xs[kk * LIN_PITCH + r] = select(0.0, arena[at], ok);
        } else {
            ws[kk * LIN_PITCH + r] = select(0.0, weights[at], ok);
        }
    }
}

@compute @workgroup_size(WG)
fn linear(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
) {
    let o0 = wid.x * LIN_TILE;
    let n0 = wid.y * LIN_TILE;
    let tx = li % LIN_REG;
    let ty = li / LIN_REG;
    let samples = min(LIN_TILE, op.batch - n0);
    let outs = min(LIN_TILE, op.out_dim - o0);
    let x0 = op.src + n0 * op.src_stride;
    let w0 = op.w_off + o0 * op.in_dim;
    // Samples ty + 8i (i < 4 in m0*, else m1*) × outputs tx + 8j (j < 4 in m*0, else m*1).
    var m00 = mat4x4<f32>();
    var m01 = m00;
    var m10 = m00;
    var m11 = m00;
    for (var t = 0u; t < op.in_dim; t += LIN_K) {
        stage_rows(0u, li, x0, op.src_stride, samples, op.in_dim, t);
        stage_rows(1u, li, w0, op.in_dim, outs, op.in_dim, t);
        workgroupBarrier();
        let len = min(LIN_K, op.in_dim - t);
        for (var kk = 0u; kk < len; kk++) {
            let ar = kk * LIN_PITCH + ty;
            let br = kk * LIN_PITCH + tx;
            let a0 = vec4(xs[ar], xs[ar + 8u], xs[ar + 16u], xs[ar + 24u]);
            let a1 = vec4(xs[ar + 32u], xs[ar + 40u], xs[ar + 48u], xs[ar + 56u]);
            let b0 = vec4(ws[br], ws[br + 8u], ws[br + 16u], ws[br + 24u]);
            let b1 = vec4(ws[br + 32u], ws[br + 40u], ws[br + 48u], ws[br + 56u]);
            m00 += outer(a0, b0);
            m01 += outer(a0, b1);
            m10 += outer(a1, b0);
            m11 += outer(a1, b1);
        }
        workgroupBarrier();
    }
    var acc = array(m00, m01, m10, m11);
    let bias = op.w_off + op.out_dim * op.in_dim;
    for (var j = 0u; j < LIN_REG; j++) {
        let o = tx + LIN_REG * j;
        if (o >= outs) {
            continue;
        }
        let b = weights[bias + o0 + o];
        for (var i = 0u; i < LIN_REG; i++) {
            let n = ty + LIN_REG * i;
            if (n < samples) {
                arena[op.dst + (n0 + n) * op.dst_stride + o0 + o] =
                    activate(acc[2u * (i / 4u) + j / 4u][i % 4u][j % 4u] + b, op.act);
            }
        }
    }
}

// The same layer for a handful of samples (at most `shaders::LINEAR_ROWS_MAX`), where a tile
// of LIN_TILE samples would leave most of its invocations idle: one workgroup per (block of
// WG outputs, sample), one output per invocation, the sample's input row staged through
// workgroup memory WG floats at a time. The same order of products and bias as `linear`, so
// the two differ at most where a driver fuses a multiply–add in one and not the other.
var<workgroup> row: array<f32, WG>;

@compute @workgroup_size(WG)
fn linear_rows(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
) {
    let o = wid.x * WG + li;
    let n = wid.y;
    let x0 = op.src + n * op.src_stride;
    let wrow = op.w_off + min(o, op.out_dim - 1u) * op.in_dim;
    var acc = 0.0;
    for (var t = 0u; t < op.in_dim; t += WG) {
        let j = t + li;
        row[li] = select(0.0, arena[x0 + min(j, op.in_dim - 1u)], j < op.in_dim);
        workgroupBarrier();
        let len = min(WG, op.in_dim - t);
        for (var kk = 0u; kk < len; kk++) {
            acc += row[kk] * weights[wrow + t + kk];
        }
        workgroupBarrier();
    }
    if (o < op.out_dim) {
        acc += weights[op.w_off + op.out_dim * op.in_dim + o];
        arena[op.dst + n * op.dst_stride + o] = activate(acc, op.act);
    }
}
