/* Test harness: the firmware's integer float32 helpers on lines from stdin ("op a b c" in decimal, bits in
   hex), one result per line, for test_f32_helpers.py to compare with exact rational arithmetic. */
#include <stdio.h>
#include <string.h>

#include "fw_f32.h"

int main(void)
{
    char op[16];
    unsigned long bits;
    long a, b, c;
    while (scanf("%15s", op) == 1) {
        if (strcmp(op, "to_fx") == 0 && scanf("%lx %ld", &bits, &a) == 2) {
            printf("%ld\n", (long)fw_f32_to_fx((uint32_t)bits, (int32_t)a));
        } else if (strcmp(op, "from_fx") == 0 && scanf("%ld %ld", &a, &b) == 2) {
            printf("%08lx\n", (unsigned long)fw_fx_to_f32((int32_t)a, (int32_t)b));
        } else if (strcmp(op, "mul") == 0 && scanf("%lx %ld %ld %ld", &bits, &a, &b, &c) == 4) {
            printf("%ld\n", (long)fw_f32_mul((uint32_t)bits, (int32_t)a, (int32_t)b, (int32_t)c));
        } else if (strcmp(op, "div") == 0 && scanf("%lx %ld %ld", &bits, &a, &b) == 3) {
            printf("%08lx\n", (unsigned long)fw_f32_div((uint32_t)bits, (int32_t)a, (int32_t)b));
        } else if (strcmp(op, "cmp") == 0 && scanf("%lx %ld", &bits, &a) == 2) {
            printf("%d\n", fw_f32_cmp((uint32_t)bits, (uint32_t)a));
        } else {
            return 1;
        }
    }
    return 0;
}
