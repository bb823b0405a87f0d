// Struct layouts shared by C++ (engine/) and GLSL (shaders/): written once, included by both.
// In C++ the types map to <cstdint>; in GLSL to the scalar/vector types of the same size.
// Every push-constant block is std430-compatible: 4-byte scalars only, no vec3.
#ifndef BTFZ_SHARED_H
#define BTFZ_SHARED_H

#ifdef __cplusplus
#include <cstdint>
#define BTFZ_UINT uint32_t
#define BTFZ_FLOAT float
#define BTFZ_STRUCT(name) struct name
namespace btfz::gpu {
#else
#define BTFZ_UINT uint
#define BTFZ_FLOAT float
#define BTFZ_STRUCT(name) struct name
#endif

// Workgroup sizes (the C++ side dispatches ceil(n / size) groups).
#define BTFZ_WG_1D 64u
#define BTFZ_MODE_TILE 4u   // outputs per invocation along each tiled axis in mode products/GEMM

#ifdef __cplusplus
}  // namespace btfz::gpu
#endif
#endif
