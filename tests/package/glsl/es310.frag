#version 310 es
#extension GL_GOOGLE_include_directive : require
// GLSL ES 3.10 fragment shader: highp by declaration, as the include requires.
precision highp float;
precision highp int;
#define BTFZ_BINDING 0
#include "btfz_decode.glsl"
in vec2 uv;
in vec3 light;
in vec3 view;
layout(location = 0) out vec4 color;
void main() {
    uvec2 t = uvec2(uv * vec2(BTFZ_WORD(BTFZ_GPU_WIDTH), BTFZ_WORD(BTFZ_GPU_HEIGHT)));
    color = vec4(btfz_rgb(t.x, t.y, normalize(light), normalize(view)), 1.0);
}
