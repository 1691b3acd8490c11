// 2-D convolution, stride 1, no padding ("valid"), weight [out_c, in_c, k, k] then bias
// [out_c] (PyTorch's layout, as `nn::Conv2d`), fused with the activation `op.act`.
// Input [batch, in_c, h, w] at op.src, output [batch, out_c, h−k+1, w−k+1] at op.dst.
//
// Each workgroup computes WG output positions × CONV_OUT output channels of one sample: an
// invocation holds one position's CONV_OUT accumulators, so every input value it reads
// (neighbouring invocations read neighbouring floats) feeds CONV_OUT outputs. The weights of
// the workgroup's channels are staged through workgroup memory CONV_TAPS taps at a time
// (a tap is one (input channel, ky, kx)), read once per workgroup and broadcast from there.
// Every output sums its taps in (channel, ky, kx) order, then adds the bias, as the
// one-output-per-invocation kernel this replaced did. CONV_OUT comes from the prelude.
const CONV_TAPS: u32 = 144u;
var<workgroup> cw: array<f32, CONV_TAPS * CONV_OUT>; // [CONV_TAPS][CONV_OUT]

@compute @workgroup_size(WG)
fn conv2d(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
) {
    let k = op.kernel;
    let oh = op.h - k + 1u;
    let ow = op.w - k + 1u;
    let positions = oh * ow;
    let pos = wid.x * WG + li;
    let oc0 = wid.y * CONV_OUT;
    let n = wid.z;
    let chans = min(CONV_OUT, op.out_dim - oc0);
    let taps = op.in_dim * k * k;
    let p = min(pos, positions - 1u);
    let x0 = op.src + n * op.src_stride + (p / ow) * op.w + p % ow;
    let w0 = op.w_off + oc0 * taps;
    // Channels 0–3 and 4–7 (CONV_OUT = 8): named vectors, not an indexed array, so that
    // the compilers keep them in registers.
    var lo = vec4(0.0);
    var hi = vec4(0.0);
    // The tap (c, ky, kx) the next staged block starts at, and its input offset.
    var c = 0u;
    var ky = 0u;
    var kx = 0u;
    for (var t = 0u; t < taps; t += CONV_TAPS) {
        let len = min(CONV_TAPS, taps - t);
        for (var e = li; e < CONV_OUT * CONV_TAPS; e += WG) {
            let q = e / CONV_TAPS;
            let r = e % CONV_TAPS;
            let ok = q < chans && r < len;
            let at = w0 + min(q, chans - 1u) * taps + t + min(r, len - 1u);
            cw[r * CONV_OUT + q] = select(0.0, weights[at], ok);
        }
        workgroupBarrier();
        for (var r = 0u; r < len; r++) {
            let xv = arena[x0 + c * op.h * op.w + ky * op.w + kx];
            let b = r * CONV_OUT;
            lo += vec4(cw[b], cw[b + 1u], cw[b + 2u], cw[b + 3u]) * xv;
            hi += vec4(cw[b + 4u], cw[b + 5u], cw[b + 6u], cw[b + 7u]) * xv;
            kx += 1u;
            if (kx == k) {
                kx = 0u;
                ky += 1u;
                if (ky == k) {
                    ky = 0u;
                    c += 1u;
                }
            }
        }
        workgroupBarrier();
    }
    if (pos >= positions) {
        return;
    }
    let acc = array(lo, hi);
    let bias = op.w_off + op.out_dim * taps;
    for (var q = 0u; q < chans; q++) {
        let oc = oc0 + q;
        arena[op.dst + n * op.dst_stride + oc * positions + pos] =
            activate(acc[q / 4u][q % 4u] + weights[bias + oc], op.act);
    }
}
