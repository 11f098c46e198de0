#version 450
// Projected tetrahedra, per fragment: the exact front and back points of the ray's segment
// through the tet, cut at the near plane and at the opaque surface's depth (read from the
// opaque pass's depth buffer), then the optical model integrated exactly for a piecewise
// linear transfer function (the baked one, simplified): the segment is split where the scalar
// crosses a node, and each piece, with colour and extinction linear along it, is integrated by
// partial pre-integration (Moreland & Angel 2004):
//   C = c_f (1 - psi) + c_b (psi - zeta),  alpha = 1 - zeta,
//   zeta = exp(-(x_f + x_b)/2),  psi = int_0^1 exp(-(x_f u + (x_b - x_f) u^2 / 2)) du,
// x = tau * length. psi comes from a table over gamma = x/(1+x) (bilinear), or a series when
// x_f + x_b is small (where the table's absolute error would be large relative to alpha).
// Output is premultiplied, blended back to front with (ONE, ONE_MINUS_SRC_ALPHA).

layout(location = 0) in vec4 front; // front point (eye space), front scalar
layout(location = 1) in vec3 back;  // r, r*zb, r*sb

layout(input_attachment_index = 0, set = 0, binding = 0) uniform subpassInput opaque_depth;
// Node k: nodes[2k] = (r, g, b, opacity), nodes[2k+1].x = normalized scalar u. Node 0 and the
// last node are sentinels far outside 0..1 carrying the end values (the transfer function is
// clamped outside its range).
layout(std430, set = 0, binding = 1) readonly buffer Nodes { vec4 nodes[]; };
// seg[c]: the segment (between padded nodes seg[c] and seg[c]+1) holding cell c of the lookup.
layout(std430, set = 0, binding = 2) readonly buffer Segs { uint seg[]; };
layout(std430, set = 0, binding = 3) readonly buffer Psi { float psi[]; };

layout(constant_id = 0) const int PSI_N = 256;
layout(constant_id = 1) const int MAX_STEPS = 64;
// Benchmarking only: a constant colour, to measure the raw triangle setup and fill rates.
layout(constant_id = 2) const bool TRIVIAL = false;

layout(push_constant) uniform Push {
    mat4 proj;
    vec4 depth; // P22, P23, near, unused
    vec4 tf;    // 1/unit_distance, range lo, 1/(hi-lo), cells of the segment lookup
} pc;

layout(location = 0) out vec4 out_color;

int segment_of(float u) {
    if (u < 0.0) return 0;
    int cells = int(pc.tf.w);
    int c = min(int(u * float(cells)), cells - 1);
    return int(seg[c]);
}

float node_x(int k) { return nodes[2 * k + 1].x; }

vec4 tf_at(int j, float u) {
    float x0 = node_x(j);
    float x1 = node_x(j + 1);
    float t = clamp((u - x0) / (x1 - x0), 0.0, 1.0);
    return mix(nodes[2 * j], nodes[2 * j + 2], t);
}

float psi_fetch(int i, int j) { return psi[j * PSI_N + i]; }

float psi_table(float xf, float xb) {
    float gf = xf / (1.0 + xf) * float(PSI_N - 1);
    float gb = xb / (1.0 + xb) * float(PSI_N - 1);
    int i = min(int(gf), PSI_N - 2);
    int j = min(int(gb), PSI_N - 2);
    float tx = gf - float(i);
    float ty = gb - float(j);
    float a = mix(psi_fetch(i, j), psi_fetch(i + 1, j), tx);
    float b = mix(psi_fetch(i, j + 1), psi_fetch(i + 1, j + 1), tx);
    return mix(a, b, ty);
}

// One piece with colour and extinction linear from vf (front) to vb (back) over length len.
vec4 piece(vec4 vf, vec4 vb, float len) {
    float xf = vf.a * pc.tf.x * len;
    float xb = vb.a * pc.tf.x * len;
    float s = xf + xb;
    float one_minus_psi;
    float one_minus_zeta;
    if (s < 0.1) {
        // f(u) = A u + B u^2; 1 - psi = int (f - f^2/2 + f^3/6 - f^4/24) du
        float A = xf;
        float B = 0.5 * (xb - xf);
        float f1 = A / 2.0 + B / 3.0;
        float f2 = A * A / 3.0 + A * B / 2.0 + B * B / 5.0;
        float f3 = A * A * A / 4.0 + 0.6 * A * A * B + A * B * B / 2.0 + B * B * B / 7.0;
        float f4 = A * A * A * A / 5.0 + 2.0 * A * A * A * B / 3.0 + 6.0 * A * A * B * B / 7.0
                 + A * B * B * B / 2.0 + B * B * B * B / 9.0;
        one_minus_psi = f1 - f2 / 2.0 + f3 / 6.0 - f4 / 24.0;
        float g = 0.5 * s;
        one_minus_zeta = g * (1.0 - g / 2.0 * (1.0 - g / 3.0 * (1.0 - g / 4.0 * (1.0 - g / 5.0))));
    } else {
        one_minus_psi = 1.0 - psi_table(xf, xb);
        one_minus_zeta = 1.0 - exp(-0.5 * s);
    }
    vec3 c = vf.rgb * one_minus_psi + vb.rgb * (one_minus_zeta - one_minus_psi);
    return vec4(c, one_minus_zeta);
}

vec4 integrate(float uf, float ub, float len) {
    float du = ub - uf;
    int j = segment_of(uf);
    vec4 vcur = tf_at(j, uf);
    if (abs(du) < 1e-7) {
        return piece(vcur, vcur, len);
    }
    int dir = du > 0.0 ? 1 : -1;
    float inv = len / abs(du);
    float ucur = uf;
    vec4 acc = vec4(0.0);
    for (int it = 0; it < MAX_STEPS; ++it) {
        int bnode = dir > 0 ? j + 1 : j;
        float bound = node_x(bnode);
        bool last = dir > 0 ? bound >= ub : bound <= ub;
        vec4 vnext;
        float unext;
        if (last || it == MAX_STEPS - 1) {
            last = true;
            unext = ub;
            vnext = tf_at(segment_of(ub), ub);
        } else {
            unext = bound;
            vnext = nodes[2 * bnode];
        }
        vec4 p = piece(vcur, vnext, abs(unext - ucur) * inv);
        acc += (1.0 - acc.a) * p;
        if (last) break;
        ucur = unext;
        vcur = vnext;
        j += dir;
    }
    return acc;
}

void main() {
    if (TRIVIAL) {
        out_color = vec4(0.0, 0.0, 0.0, 0.001);
        return;
    }
    float zf = front.z;
    float sf = front.w;
    float zb = back.y / back.x;
    float sb = back.z / back.x;
    float df = -zf;
    float db = -zb;
    if (db < df) {
        float t = df; df = db; db = t;
        t = sf; sf = sb; sb = t;
    }
    bool parallel = pc.proj[3][3] == 1.0;
    float d = subpassLoad(opaque_depth).r;
    // Window depth -> distance along the view axis (inverse of the projection's z row).
    float dop = parallel ? -(d - pc.depth.y) / pc.depth.x : pc.depth.y / (d + pc.depth.x);
    float da = max(df, pc.depth.z);
    float dz = min(db, dop);
    if (!(dz > da)) discard;
    float span = db - df;
    float ta = span > 0.0 ? (da - df) / span : 0.0;
    float tz = span > 0.0 ? (dz - df) / span : 0.0;
    float s0 = mix(sf, sb, ta);
    float s1 = mix(sf, sb, tz);
    float ray = parallel ? 1.0 : length(front.xyz) / max(-zf, 1e-30);
    float len = (dz - da) * ray;
    float u0 = (s0 - pc.tf.y) * pc.tf.z;
    float u1 = (s1 - pc.tf.y) * pc.tf.z;
    if (isnan(u0) || isnan(u1) || isnan(len)) discard;
    out_color = integrate(u0, u1, len);
}
