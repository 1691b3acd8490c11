// The kernels of a training tape (`compute::tape`): one entry point per operation kind, each
// the WGSL twin of `compute::tape_cpu` (the same expressions, sums in the same order). Every
// dispatch runs one operation for `wid.z`-th seed, whose state starts `wid.z·p.seed_stride`
// floats into `state` and whose replay `wid.z·p.replay_stride` into `replay`; a seed whose
// active flag (`p.active_at`) is 0 skips every operation. Field names of
// `p` follow `compute::shaders::TapeParams`; each kernel's comment says what they mean.

// --- gemm: C[m×n] = act(A[m×k]·B[k×n] + bias) or C += A·B (flags bit 0), A at a with
// strides a_rs/a_cs, B at b with b_rs/b_cs, C row-major at c, bias at d (flags bit 1), act
// code in `code`. The register tiling of `linear.wgsl` (8 × 8 invocations of 8 × 8 outputs,
// held as four 4 × 4 `outer`-product sums), with general strides: each output sums its
// products in k order, then adds the bias.
const G_REG: u32 = 8u;
const G_K: u32 = 8u;
const G_PITCH: u32 = 65u;
var<workgroup> ga: array<f32, G_K * G_PITCH>;
var<workgroup> gb: array<f32, G_K * G_PITCH>;
var<workgroup> g_active: u32;

@compute @workgroup_size(WG)
fn gemm(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let s = wid.z * p.seed_stride;
    // The whole workgroup is one seed's: skip it as one, before any barrier.
    if (li == 0u) {
        g_active = select(1u, 0u, inactive(s));
    }
    if (workgroupUniformLoad(&g_active) == 0u) {
        return;
    }
    let n0 = wid.x * TILE;
    let m0 = wid.y * TILE;
    let tx = li % G_REG;
    let ty = li / G_REG;
    let rows = min(TILE, p.m - m0);
    let cols = min(TILE, p.n - n0);
    var m00 = mat4x4<f32>();
    var m01 = m00;
    var m10 = m00;
    var m11 = m00;
    for (var t = 0u; t < p.k; t += G_K) {
        for (var e = li; e < TILE * G_K; e += WG) {
            let r = e / G_K;
            let kk = e % G_K;
            let kc = min(t + kk, p.k - 1u);
            let ai = s + p.a + min(m0 + r, p.m - 1u) * p.a_rs + kc * p.a_cs;
            ga[kk * G_PITCH + r] = select(0.0, state[ai], r < rows && t + kk < p.k);
            let bi = s + p.b + kc * p.b_rs + min(n0 + r, p.n - 1u) * p.b_cs;
            gb[kk * G_PITCH + r] = select(0.0, state[bi], r < cols && t + kk < p.k);
        }
        workgroupBarrier();
        let len = min(G_K, p.k - t);
        for (var kk = 0u; kk < len; kk++) {
            let ar = kk * G_PITCH + ty;
            let br = kk * G_PITCH + tx;
            let a0 = vec4(ga[ar], ga[ar + 8u], ga[ar + 16u], ga[ar + 24u]);
            let a1 = vec4(ga[ar + 32u], ga[ar + 40u], ga[ar + 48u], ga[ar + 56u]);
            let b0 = vec4(gb[br], gb[br + 8u], gb[br + 16u], gb[br + 24u]);
            let b1 = vec4(gb[br + 32u], gb[br + 40u], gb[br + 48u], gb[br + 56u]);
            m00 += outer(a0, b0);
            m01 += outer(a0, b1);
            m10 += outer(a1, b0);
            m11 += outer(a1, b1);
        }
        workgroupBarrier();
    }
    var acc = array(m00, m01, m10, m11);
    let accumulate = (p.flags & 1u) != 0u;
    let has_bias = (p.flags & 2u) != 0u;
    for (var j = 0u; j < G_REG; j++) {
        let o = tx + G_REG * j;
        if (o >= cols) {
            continue;
        }
        var bias = 0.0;
        if (has_bias) {
            bias = state[s + p.d + n0 + o];
        }
        for (var i = 0u; i < G_REG; i++) {
            let r = ty + G_REG * i;
            if (r < rows) {
                let at = s + p.c + (m0 + r) * p.n + n0 + o;
                let v = acc[2u * (i / 4u) + j / 4u][i % 4u][j % 4u];
                if (accumulate) {
                    state[at] = v + state[at];
                } else if (has_bias) {
                    state[at] = activate(v + bias, p.code);
                } else {
                    state[at] = activate(v, p.code);
                }
            }
        }
    }
}

// --- col_sum: dst[j] += Σ_i src(i, j) in row order; src at a (a_rs, a_cs), m rows, n
// columns, dst at c. One invocation per column.
@compute @workgroup_size(WG)
fn col_sum(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = gid.x;
    if (j >= p.n) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    var acc = state[s + p.c + j];
    for (var i = 0u; i < p.m; i++) {
        acc += state[s + p.a + i * p.a_rs + j * p.a_cs];
    }
    state[s + p.c + j] = acc;
}

// --- layer_norm: m rows of n features from a into c (act `code`), gain/bias at b, x̂ at d,
// 1/σ at e, ε = f0. One invocation per row; mean, then variance, as two passes.
@compute @workgroup_size(WG)
fn layer_norm(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let d = p.n;
    let x0 = s + p.a + r * d;
    var mean = 0.0;
    for (var i = 0u; i < d; i++) {
        mean += state[x0 + i];
    }
    mean /= f32(d);
    var var_ = 0.0;
    for (var i = 0u; i < d; i++) {
        let c = state[x0 + i] - mean;
        var_ += c * c;
    }
    var_ /= f32(d);
    let rstd = 1.0 / sqrt(var_ + p.f0);
    state[s + p.e + r] = rstd;
    for (var i = 0u; i < d; i++) {
        let h = (state[x0 + i] - mean) * rstd;
        state[s + p.d + r * d + i] = h;
        let y = h * state[s + p.b + i] + state[s + p.b + d + i];
        state[s + p.c + r * d + i] = activate(y, p.code);
    }
}

// --- layer_norm_dx: the input gradient of m rows of n features: x̂ at a, 1/σ at b, dy at c,
// gain at d, dx at e. One invocation per row.
@compute @workgroup_size(WG)
fn layer_norm_dx(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let d = p.n;
    var sum_dh = 0.0;
    var sum_dh_h = 0.0;
    for (var j = 0u; j < d; j++) {
        let dh = state[s + p.c + r * d + j] * state[s + p.d + j];
        sum_dh += dh;
        sum_dh_h += dh * state[s + p.a + r * d + j];
    }
    let inv = 1.0 / f32(d);
    let rstd = state[s + p.b + r];
    for (var j = 0u; j < d; j++) {
        let dh = state[s + p.c + r * d + j] * state[s + p.d + j];
        let h = state[s + p.a + r * d + j];
        state[s + p.e + r * d + j] = rstd * (dh - inv * sum_dh - h * inv * sum_dh_h);
    }
}

// --- layer_norm_dparams: dγ[j] += Σ_i dy·x̂ and dβ[j] += Σ_i dy in row order: x̂ at a, dy at
// c, dγ then dβ at f. One invocation per feature.
@compute @workgroup_size(WG)
fn layer_norm_dparams(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = gid.x;
    if (j >= p.n) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let d = p.n;
    var dg = state[s + p.f + j];
    var db = state[s + p.f + d + j];
    for (var r = 0u; r < p.m; r++) {
        let g = state[s + p.c + r * d + j];
        dg += g * state[s + p.a + r * d + j];
        db += g;
    }
    state[s + p.f + j] = dg;
    state[s + p.f + d + j] = db;
}

// --- map: dst(i, j) = f(a(i, j), b(i, j)) over m × n, f by `code` (`MapFn::code`), its
// constants f0, f1; a at a (a_rs, a_cs), b at b (b_rs, b_cs), dst at c (d = rows' stride,
// e = columns' stride). x over columns, y over rows.
@compute @workgroup_size(WG)
fn map(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = gid.x;
    let i = gid.y;
    if (j >= p.n || i >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let x = state[s + p.a + i * p.a_rs + j * p.a_cs];
    var y = 0.0;
    if (p.code == 1u || p.code == 2u || p.code == 3u || p.code == 5u || p.code == 7u) {
        y = state[s + p.b + i * p.b_rs + j * p.b_cs];
    }
    var v = x;
    switch p.code {
        case 1u: { v = x + y; }
        case 2u: { v = x * (1.0 - y * y); }
        case 3u: { v = select(x, 0.0, y <= 0.0); }
        case 4u: { v = half_cosine(x); }
        case 5u: { v = x * (0.5 * sin_accurate(y)); }
        case 6u: { v = clamp(x, p.f0, p.f1); }
        case 7u: { v = select(0.0, x, y >= p.f0 && y <= p.f1); }
        case 8u: { v = p.f0; }
        default: {}
    }
    state[s + p.c + i * p.d + j * p.e] = v;
}

// --- sample: m rows of k = n actions: μ at a, log σ at b, ε at c, action at d, log π at e.
// One invocation per row.
@compute @workgroup_size(WG)
fn sample(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    var sum = 0.0;
    for (var j = 0u; j < p.n; j++) {
        let i = s + r * p.n + j;
        let ls = state[p.b + i];
        let e = state[p.c + i];
        let u = state[p.a + i] + exp(ls) * e;
        sum += -0.5 * e * e - ls - HALF_LOG_2PI;
        sum -= 2.0 * (LN_2 - u - softplus(-2.0 * u));
        state[p.d + i] = tanh_accurate(u);
    }
    state[s + p.e + r] = sum;
}

// --- sample_backward: m × n elements: log σ at a, ε at b, action at c, ∂L/∂a at d,
// ∂L/∂log π = state[e]·f0, ∂L/∂μ at f, ∂L/∂log σ at g. One invocation per element.
@compute @workgroup_size(WG)
fn sample_backward(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= p.m * p.n) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let dlp = state[s + p.e] * p.f0;
    let a = state[s + p.c + i];
    let gu = state[s + p.d + i] * (1.0 - a * a) + dlp * 2.0 * a;
    state[s + p.f + i] = gu;
    state[s + p.g + i] = gu * exp(state[s + p.a + i]) * state[s + p.b + i] - dlp;
}

// --- min_heads: dst[i] = min_j values[j·m + i] over n heads; values at a, dst at c.
@compute @workgroup_size(WG)
fn min_heads(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    var v = state[s + p.a + i];
    for (var j = 1u; j < p.n; j++) {
        v = min(v, state[s + p.a + j * p.m + i]);
    }
    state[s + p.c + i] = v;
}

// --- min_backward: dvalues (at c) of ∂L/∂min = f0 for every row, to the smallest of the n
// heads (values at a), split evenly among ties.
@compute @workgroup_size(WG)
fn min_backward(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    // The minimum and its ties in one loop: a separate loop counting the ties costs lavapipe
    // (Mesa 22.3) about 140 KB per dispatch that it never returns (tests/gpu_memory.rs).
    var v = state[s + p.a + i];
    var ties = 1u;
    for (var j = 1u; j < p.n; j++) {
        let x = state[s + p.a + j * p.m + i];
        if (x < v) {
            v = x;
            ties = 1u;
        } else if (x == v) {
            ties += 1u;
        }
    }
    let share = p.f0 / f32(ties);
    for (var j = 0u; j < p.n; j++) {
        let hit = state[s + p.a + j * p.m + i] == v;
        state[s + p.c + j * p.m + i] = select(0.0, share, hit);
    }
}

// --- q_target: dst (c) = f0·r + (1 − d)·f1·(min − α·log π): min at a, log π at b, r at d,
// done at e, α at f.
@compute @workgroup_size(WG)
fn q_target(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let soft = state[s + p.a + i] - state[s + p.f] * state[s + p.b + i];
    state[s + p.c + i] = p.f0 * state[s + p.d + i] + (1.0 - state[s + p.e + i]) * p.f1 * soft;
}

// --- success_target: dst (c) = term + (1 − term)·f1·min: min at a, term at b.
@compute @workgroup_size(WG)
fn success_target(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let t = state[s + p.b + i];
    state[s + p.c + i] = t + (1.0 - t) * p.f1 * state[s + p.a + i];
}

// --- mse: n heads × m rows of values (a) against targets (b): dvalues (c) = 2w/m·(v − y),
// and, by invocation 0, the loss (d) = w·Σ_j mean_i (v − y)², w = f0.
@compute @workgroup_size(WG)
fn mse(@builtin(global_invocation_id) gid: vec3<u32>) {
    let idx = gid.x;
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    if (idx < p.n * p.m) {
        let e = state[s + p.a + idx] - state[s + p.b + idx % p.m];
        state[s + p.c + idx] = (2.0 * p.f0 / f32(p.m)) * e;
    }
    if (idx == 0u) {
        // One flat loop over heads × rows, each head's mean added at its last row: the
        // order of the nested loops, which lavapipe (Mesa 22.3) leaks memory on every run of.
        var total = 0.0;
        var sum = 0.0;
        for (var t = 0u; t < p.n * p.m; t++) {
            let i = t % p.m;
            let e = state[s + p.a + t] - state[s + p.b + i];
            sum += e * e;
            if (i + 1u == p.m) {
                total += sum / f32(p.m);
                sum = 0.0;
            }
        }
        state[s + p.d] = p.f0 * total;
    }
}

// --- policy_loss: the loss (d) = mean_i(α·log π − min): log π at a, min at b, α at c.
@compute @workgroup_size(WG)
fn policy_loss(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x != 0u) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let alpha = state[s + p.c];
    var sum = 0.0;
    for (var i = 0u; i < p.m; i++) {
        sum += alpha * state[s + p.a + i] - state[s + p.b + i];
    }
    state[s + p.d] = sum / f32(p.m);
}

// The Adam update of one parameter (`nn::adam_update`): p, m, v at pi, mi, vi, gradient g,
// step size and √(1 − β₂ᵗ) at state[h], state[h + 1]; β₁, β₂, ε = f0, f1, f2.
fn adam_one(pi: u32, mi: u32, vi: u32, g: f32, h: u32) {
    var m = p.f0 * state[mi] + (1.0 - p.f0) * g;
    var v = p.f1 * state[vi] + (1.0 - p.f1) * g * g;
    m = select(m, 0.0, abs(m) < MIN_POSITIVE);
    v = select(v, 0.0, v < MIN_POSITIVE);
    state[mi] = m;
    state[vi] = v;
    state[pi] = state[pi] - state[h] * m / (sqrt(v) / state[h + 1u] + p.f2);
}

// --- alpha_step: g = −mean(log π + H̄) (log π at a, H̄ = f3), Adam on log α (at b, m and v
// after it, hyper at c), α (d) = exp(log α), mean log π at e. One invocation.
@compute @workgroup_size(WG)
fn alpha_step(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x != 0u) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    var sum = 0.0;
    var sum_h = 0.0;
    for (var i = 0u; i < p.m; i++) {
        let lp = state[s + p.a + i];
        sum += lp;
        sum_h += lp + p.f3;
    }
    let g = -(sum_h / f32(p.m));
    adam_one(s + p.b, s + p.b + 1u, s + p.b + 2u, g, s + p.c);
    state[s + p.d] = exp(state[s + p.b]);
    state[s + p.e] = sum / f32(p.m);
}

// --- adam: n parameters at a, gradients at b, m at c, v at d, hyper at e.
@compute @workgroup_size(WG)
fn adam(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x + gid.y * GRID_X;
    if (i >= p.n) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    adam_one(s + p.a + i, s + p.c + i, s + p.d + i, state[s + p.b + i], s + p.e);
}

// --- polyak: target (a) ← f0·online (b) + (1 − f0)·target, n floats.
@compute @workgroup_size(WG)
fn polyak(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x + gid.y * GRID_X;
    if (i >= p.n) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    state[s + p.a + i] = p.f0 * state[s + p.b + i] + (1.0 - p.f0) * state[s + p.a + i];
}

// --- gather: m replay rows (obs = n, goal = k, action = a_rs floats; row width a_cs), their
// indices the u32 bits at a, into x (b), next x (c), action (d), reward (e), terminated (f),
// done (g; truncations terminal when flags bit 0).
@compute @workgroup_size(WG)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= p.m) {
        return;
    }
    let s = gid.z * p.seed_stride;
    if (inactive(s)) {
        return;
    }
    let o = p.n;
    let g = p.k;
    let k = p.a_rs;
    let w = o + g;
    let row = gid.z * p.replay_stride + bitcast<u32>(state[s + p.a + i]) * p.a_cs;
    for (var j = 0u; j < o; j++) {
        state[s + p.b + i * w + j] = replay[row + j];
        state[s + p.c + i * w + j] = replay[row + o + g + k + 1u + j];
    }
    for (var j = 0u; j < g; j++) {
        state[s + p.b + i * w + o + j] = replay[row + o + j];
        state[s + p.c + i * w + o + j] = replay[row + o + j];
    }
    for (var j = 0u; j < k; j++) {
        state[s + p.d + i * k + j] = replay[row + o + g + j];
    }
    state[s + p.e + i] = replay[row + o + g + k];
    let t = replay[row + 2u * o + g + k + 1u] != 0.0;
    let tr = replay[row + 2u * o + g + k + 2u] != 0.0;
    state[s + p.f + i] = select(0.0, 1.0, t);
    state[s + p.g + i] = select(0.0, 1.0, t || ((p.flags & 1u) != 0u && tr));
}
