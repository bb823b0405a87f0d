#version 450
#extension GL_GOOGLE_include_directive : require
// Second pass of decode.comp: log-space channel values -> linear RGB, in place.
#include "btfz_shared.h"
#define BTFZ_SET 0
#define BTFZ_BINDING 0
#include "btfz_decode.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 1) buffer O { vec4 outv[]; };
layout(push_constant) uniform P { DecodeParams p; };

void main() {
    const uint q = gl_GlobalInvocationID.x;
    if (q >= p.count) return;
    outv[q] = vec4(btfz_to_rgb(outv[q].xyz), 0.0);
}
