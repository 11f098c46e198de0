#version 450
// Opaque pass: world-space triangles and lines with a colour per vertex.

layout(location = 0) in vec3 in_pos;
layout(location = 1) in vec3 in_color;

layout(push_constant) uniform Push {
    mat4 proj; // eye -> clip (the tile's off-axis projection)
    mat4 view; // world -> eye
} pc;

layout(location = 0) out vec3 eye_pos;
layout(location = 1) out vec3 color;

void main() {
    vec4 e = pc.view * vec4(in_pos, 1.0);
    eye_pos = e.xyz;
    color = in_color;
    gl_Position = pc.proj * e;
}
