#version 450
#extension GL_GOOGLE_include_directive : require
// OpenGL 4.50 fragment shader; the include declares the buffer at BTFZ_BINDING (no set in OpenGL).
#define BTFZ_BINDING 3
#include "btfz_decode.glsl"
layout(location = 0) in vec2 uv;
layout(location = 1) in vec3 light;
layout(location = 2) in vec3 view;
layout(location = 0) out vec4 color;
void main() {
    uvec2 t = uvec2(uv * vec2(BTFZ_WORD(BTFZ_GPU_WIDTH), BTFZ_WORD(BTFZ_GPU_HEIGHT)));
    color = vec4(btfz_rgb(t.x, t.y, normalize(light), normalize(view)), 1.0);
}
