#version 450
// Projected tetrahedra: one vertex of a Shirley-Tuchman triangle fan. `pos` is the front point
// (eye space); the back point lies on the same view ray at eye depth `zb`; `sf`/`sb` are the
// scalars there (equal on silhouette vertices). The emitted triangle lies on the tet's front
// face, so perspective-correct interpolation gives the front point and scalar exactly; back
// quantities are passed multiplied by r = w_front/w_back (and r itself), which turns the
// interpolation into the perspective-correct one of the back face's triangle.

layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 extra; // zb, sf, sb

layout(push_constant) uniform Push {
    mat4 proj;       // eye -> clip of the rendered rectangle
    vec4 depth;      // P22, P23, near, unused
    vec4 tf;         // 1/unit_distance, range lo, 1/(hi-lo), cells of the segment lookup
} pc;

layout(location = 0) out vec4 front; // front point (eye space), front scalar
layout(location = 1) out vec3 back;  // r, r*zb, r*sb with r = w_front / w_back

void main() {
    vec4 clip = pc.proj * vec4(pos, 1.0);
    gl_Position = clip;
    bool parallel = pc.proj[3][3] == 1.0;
    vec3 pb = parallel ? vec3(pos.xy, extra.x) : pos * (extra.x / pos.z);
    float r = clip.w / (pc.proj * vec4(pb, 1.0)).w;
    front = vec4(pos, extra.y);
    back = vec3(r, r * extra.x, r * extra.z);
}
