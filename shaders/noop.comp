#version 450
#extension GL_GOOGLE_include_directive : require
#include "btfz_shared.h"
layout(local_size_x = 1) in;
void main() {}
