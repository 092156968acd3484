/* IEEE-754 single-precision values held as their 32 bits and handled with integer arithmetic only, so that
   the firmware needs no floating point on a target without an FPU (the wire carries float32 in
   CONFIG_REQ/CONFIG_RESP/EMCY; everything inside the firmware is fixed point). */
#ifndef FW_F32_H
#define FW_F32_H

#include <stdint.h>

#define FW_F32_NAN 0x7FC00000ul
#define FW_F32_ZERO 0x00000000ul

int fw_f32_is_finite(uint32_t bits);
/* total order of finite values (-0 == +0): <0, 0, >0 like strcmp */
int fw_f32_cmp(uint32_t a, uint32_t b);
/* round(value * mult), saturated to int32 */
int32_t fw_f32_to_fx(uint32_t bits, int32_t mult);
/* the float32 nearest to n / div (div > 0) */
uint32_t fw_fx_to_f32(int32_t n, int32_t div);
/* round(value * x * mult / div), saturated to int32 (div > 0) */
int32_t fw_f32_mul(uint32_t bits, int32_t x, int32_t mult, int32_t div);
/* the float32 nearest to value * div / n (n != 0, div > 0) */
uint32_t fw_f32_div(uint32_t bits, int32_t n, int32_t div);

#endif
