#version 450
// Opaque triangles: colour * (AMBIENT + DIFFUSE * |n . v|), n the flat face normal (from the
// screen derivatives of the eye-space position), v the unit direction to the eye (two-sided
// headlight; renderer::scene::shade).

layout(location = 0) in vec3 eye_pos;
layout(location = 1) in vec3 color;

layout(push_constant) uniform Push {
    mat4 proj;
    mat4 view;
} pc;

layout(constant_id = 0) const float AMBIENT = 0.2;
layout(constant_id = 1) const float DIFFUSE = 0.8;

layout(location = 0) out vec4 out_color;

void main() {
    vec3 n = normalize(cross(dFdx(eye_pos), dFdy(eye_pos)));
    // A parallel projection has w = 1 (proj[3][3] = 1); its eye direction is +z.
    vec3 v = pc.proj[3][3] == 1.0 ? vec3(0.0, 0.0, 1.0) : normalize(-eye_pos);
    float k = AMBIENT + DIFFUSE * min(abs(dot(n, v)), 1.0);
    out_color = vec4(color * k, 1.0);
}
