// Keys of the sparse selection: coefficients rank by |s| (the float's bits without sign are
// monotonic in |s|), then by lower linear location (stored inverted so that larger ranks first).
uint abs_key(float v) { return floatBitsToUint(v) & 0x7fffffffu; }
uint idx_key(uint location) { return 0xffffffu - location; }
