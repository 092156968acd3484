/* Integer-only float32 helpers (see fw_f32.h). */
#include "fw_f32.h"

#define EXP(b) ((int)(((b) >> 23) & 0xFFu))

int fw_f32_is_finite(uint32_t bits)
{
    return EXP(bits) != 0xFF;
}

static uint32_t order_key(uint32_t b)
{
    if (b == 0x80000000ul) {
        b = 0u;
    }
    return (b & 0x80000000ul) ? ~b : (b | 0x80000000ul);
}

int fw_f32_cmp(uint32_t a, uint32_t b)
{
    uint32_t ka = order_key(a), kb = order_key(b);
    return (ka > kb) - (ka < kb);
}

/* |value| = mant * 2^exp2 */
static void split(uint32_t bits, uint32_t *mant, int *exp2)
{
    int e = EXP(bits);
    *mant = bits & 0x7FFFFFul;
    if (e == 0) {
        *exp2 = -149;
    } else {
        *mant |= 0x800000ul;
        *exp2 = e - 150;
    }
}

/* round(p * 2^sh) for p < 2^63, saturated at INT32_MAX */
static int32_t shift_round_sat(uint64_t p, int sh)
{
    if (p == 0u) {
        return 0;
    }
    if (sh >= 0) {
        if (sh > 31 || p > ((uint64_t)INT32_MAX >> sh)) {
            return INT32_MAX;
        }
        return (int32_t)(p << sh);
    }
    if (sh < -62) {
        return 0;
    }
    p = (p + ((uint64_t)1 << (-sh - 1))) >> (-sh);
    return p > (uint64_t)INT32_MAX ? INT32_MAX : (int32_t)p;
}

int32_t fw_f32_to_fx(uint32_t bits, int32_t mult)
{
    uint32_t mant;
    int e;
    int neg = (int)(bits >> 31) ^ (mult < 0);
    int32_t r;
    if (!fw_f32_is_finite(bits)) {
        return 0;
    }
    split(bits, &mant, &e);
    r = shift_round_sat((uint64_t)mant * (uint64_t)(mult < 0 ? -(int64_t)mult : mult), e);
    return neg ? -r : r;
}

int32_t fw_f32_mul(uint32_t bits, int32_t x, int32_t mult, int32_t div)
{
    uint32_t mant;
    int e;
    uint64_t ax = x < 0 ? (uint64_t)(-(int64_t)x) : (uint64_t)x;
    uint64_t am = mult < 0 ? (uint64_t)(-(int64_t)mult) : (uint64_t)mult;
    uint64_t p;
    int neg = (int)(bits >> 31) ^ (x < 0) ^ (mult < 0);
    int32_t r;
    if (!fw_f32_is_finite(bits) || div <= 0) {
        return 0;
    }
    split(bits, &mant, &e);
    p = (uint64_t)mant * ax;                      /* < 2^55 */
    while (p >= ((uint64_t)1 << 32)) {            /* keep 32 significant bits so that * mult fits */
        p >>= 1;
        e++;
    }
    p *= am;                                      /* < 2^63 */
    if (div > 1) {                                /* (div == 1, the load cell's case: no 64-bit division) */
        while (p != 0u && p < ((uint64_t)1 << 54)) {   /* scale up before dividing: keep precision */
            p <<= 1;
            e--;
        }
        p = (p + (uint64_t)div / 2u) / (uint64_t)div;
    }
    r = shift_round_sat(p, e);
    return neg ? -r : r;
}

/* the float32 nearest to num / den * 2^exp2 (num < 2^56, 0 < den < 2^32) */
static uint32_t make_f32(int neg, uint64_t num, uint64_t den, int exp2)
{
    uint64_t q, rem;
    int e;
    if (num == 0u) {
        return neg ? 0x80000000ul : 0u;
    }
    /* normalise num / den into [2^23, 2^24) by comparisons (den << 24 <= 2^56: no overflow), then divide once */
    while (num >= (den << 24)) {
        den <<= 1;
        exp2++;
    }
    while (num < (den << 23)) {
        num <<= 1;
        exp2--;
    }
    q = num / den;
    rem = num % den;
    if (2u * rem > den || (2u * rem == den && (q & 1u))) {
        q++;
        if (q == ((uint64_t)1 << 24)) {
            q >>= 1;
            exp2++;
        }
    }
    e = exp2 + 150;
    if (e >= 0xFF) {
        return (neg ? 0x80000000ul : 0u) | 0x7F7FFFFFul;     /* saturate at the largest finite value */
    }
    if (e <= 0) {
        return neg ? 0x80000000ul : 0u;                      /* below the normal range: zero */
    }
    return (neg ? 0x80000000ul : 0u) | ((uint32_t)e << 23) | (uint32_t)(q & 0x7FFFFFul);
}

uint32_t fw_fx_to_f32(int32_t n, int32_t div)
{
    uint64_t a = n < 0 ? (uint64_t)(-(int64_t)n) : (uint64_t)n;
    return make_f32(n < 0, a, (uint64_t)(div > 0 ? div : 1), 0);
}

uint32_t fw_f32_div(uint32_t bits, int32_t n, int32_t div)
{
    uint32_t mant;
    int e;
    uint64_t an = n < 0 ? (uint64_t)(-(int64_t)n) : (uint64_t)n;
    if (!fw_f32_is_finite(bits) || n == 0 || div <= 0) {
        return FW_F32_NAN;
    }
    split(bits, &mant, &e);
    return make_f32((int)(bits >> 31) ^ (n < 0), (uint64_t)mant * (uint64_t)div, an, e);
}
