// Float-float ("double-single") arithmetic: a value hi + lo with |lo| <= ulp(hi)/2, about 48
// significant bits from 32-bit floats, so error sums stay exact enough on devices without fp64.
vec2 ff_add(vec2 a, float b) {
    precise float s = a.x + b;
    precise float v = s - a.x;
    precise float e = (a.x - (s - v)) + (b - v);
    precise float lo = a.y + e;
    precise float hi = s + lo;
    precise float lo2 = lo - (hi - s);
    return vec2(hi, lo2);
}
bool ff_le(vec2 a, vec2 b) { return a.x < b.x || (a.x == b.x && a.y <= b.y); }
bool ff_lt(vec2 a, vec2 b) { return a.x < b.x || (a.x == b.x && a.y < b.y); }
