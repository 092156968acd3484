/* Load-cell amplifier (HX711 / NAU7802): 24-bit conversions at sample_rate, firmware tare (offset, counts)
   and calibration (scale, N/count):  force = (mean of the last `averaging` samples - offset) * scale.
   An invalid conversion latches SENSOR.  Safe state: measurement continues. */
#include "bench_wire.h"
#include "fw_class.h"
#include "fw_f32.h"
#include "fw_hal.h"

#define ADC_MAX 8388607l
#define ADC_MIN (-8388608l)
#define SUB 16                          /* offset and means in 1/16 count (devices.toml "count" fx unit) */

static int decode(const uint8_t *data, uint8_t dlc, fw_command_t *cmd)
{
    struct bench_wire_loadcell0_command_t *c = &cmd->loadcell;
    if (dlc != BENCH_WIRE_LOADCELL0_COMMAND_LENGTH || bench_wire_loadcell0_command_unpack(c, data, dlc) != 0) {
        return -1;
    }
    return bench_wire_loadcell0_command_action_is_in_range(c->action)
           && bench_wire_loadcell0_command_averaging_is_in_range(c->averaging) ? 0 : -1;
}

static int check(const fw_device_t *d, const fw_command_t *cmd, uint16_t *detail, uint32_t *value)
{
    (void)d; (void)cmd; (void)detail; (void)value;
    return 0;
}

static uint8_t clamp_n(int32_t n)
{
    return (uint8_t)(n < 1 ? 1 : (n > FW_LC_RING ? FW_LC_RING : n));
}

/* mean of the last n samples in 1/16 count; the offset when there is none */
static int32_t mean_sub(const fw_device_t *d, int32_t n)
{
    const fw_loadcell_t *l = &d->u.loadcell;
    int32_t sum = 0, q, r;                       /* |sum| <= 64 * 2^23: 32 bits suffice */
    uint8_t k, m = clamp_n(n), i;
    if (l->count == 0u) {
        return fw_param(d, FW_P_LOADCELL_OFFSET);
    }
    if (m > l->count) {
        m = l->count;
    }
    i = l->head;
    for (k = 0; k < m; k++) {
        i = i == 0u ? (uint8_t)(FW_LC_RING - 1u) : (uint8_t)(i - 1u);
        sum += l->ring[i];
    }
    q = sum / m;                                 /* mean * 16, rounded: q * 16 + (r * 16) / m */
    r = sum - q * m;
    return q * SUB + (r * SUB + (r >= 0 ? m / 2 : -(m / 2))) / m;
}

static void tare(fw_device_t *d)
{
    int32_t m = mean_sub(d, d->desc->model[FW_M_TARE_SAMPLES]);
    fw_set_param_bits(d, FW_P_LOADCELL_OFFSET, fw_fx_to_f32(m, SUB));
}

static void apply(fw_device_t *d, const fw_command_t *cmd, uint32_t t)
{
    (void)t;
    d->u.loadcell.averaging = cmd->loadcell.averaging;
    if (cmd->loadcell.action == 1u) {
        tare(d);
    }
}

static uint8_t special_op(fw_device_t *d, uint8_t op, uint32_t value, uint32_t *out)
{
    int32_t delta;
    uint32_t scale;
    const FW_ROM fw_param_t *p = &d->cls->params[FW_P_LOADCELL_SCALE];
    if (op == FW_OP_TARE) {
        tare(d);
        *out = d->cfg[FW_P_LOADCELL_OFFSET];
        return FW_RESULT_OK;
    }
    delta = mean_sub(d, d->desc->model[FW_M_TARE_SAMPLES]) - fw_param(d, FW_P_LOADCELL_OFFSET);
    *out = d->cfg[FW_P_LOADCELL_SCALE];
    if (delta == 0) {
        return FW_RESULT_OUT_OF_RANGE;
    }
    scale = fw_f32_div(value, delta, SUB);               /* N / count */
    if (fw_f32_cmp(scale, p->min_bits) < 0 || fw_f32_cmp(scale, p->max_bits) > 0) {
        return FW_RESULT_OUT_OF_RANGE;
    }
    fw_set_param_bits(d, FW_P_LOADCELL_SCALE, scale);
    *out = scale;
    return FW_RESULT_OK;
}

static void init_physics(fw_device_t *d)
{
    (void)d;
}

static void reset_outputs(fw_device_t *d)
{
    fw_loadcell_t *l = &d->u.loadcell;
    l->head = 0;
    l->count = 0;
    l->averaging = 1;
    l->next_sample_t = d->boot_t;
    l->new_sample = 0;
    l->saturated = 0;
    l->cfg_rate = -1;
}

static void safe_state(fw_device_t *d)
{
    (void)d;
}

static void sample(fw_device_t *d, uint32_t t)
{
    fw_loadcell_t *l = &d->u.loadcell;
    int32_t raw;
    if (!fw_hal_adc_read(d->index, &raw)) {
        fw_raise_fault(d, t, FW_FAULT_SENSOR, 0, FW_F32_NAN);
        return;
    }
    l->saturated = raw >= ADC_MAX || raw <= ADC_MIN;
    l->ring[l->head] = fw_clip(raw, ADC_MIN, ADC_MAX);
    l->head = (uint8_t)((l->head + 1u) % FW_LC_RING);
    if (l->count < FW_LC_RING) {
        l->count++;
    }
    l->new_sample = 1;
}

static void physics(fw_device_t *d, uint32_t t, uint32_t dt_us)
{
    fw_loadcell_t *l = &d->u.loadcell;
    int32_t rate_mhz = fw_param(d, FW_P_LOADCELL_SAMPLE_RATE);
    uint32_t period;
    uint8_t guard = 0;
    (void)dt_us;
    if (rate_mhz != l->cfg_rate) {                 /* the division only when sample_rate changed */
        l->cfg_rate = rate_mhz;
        l->period_us = (uint32_t)(1000000000ul / (uint32_t)(rate_mhz > 0 ? rate_mhz : 1));
    }
    period = l->period_us;
    while ((int32_t)(t - l->next_sample_t) >= 0 && guard++ < 64u) {
        sample(d, l->next_sample_t);
        l->next_sample_t += period;
    }
    if ((int32_t)(t - l->next_sample_t) >= 0) {
        l->next_sample_t = t + period;            /* fell far behind: resume on a fresh grid */
    }
}

static void send_status(fw_device_t *d, uint32_t t)
{
    fw_loadcell_t *l = &d->u.loadcell;
    struct bench_wire_loadcell0_status_t st;
    uint8_t buf[8];
    int32_t delta = mean_sub(d, l->averaging) - fw_param(d, FW_P_LOADCELL_OFFSET);
    (void)t;
    /* force in uN (the wire's 1e-6 N) = scale [N/count] * delta [1/16 count] * 1e6 / 16 */
    st.force = fw_clip(fw_f32_mul(d->cfg[FW_P_LOADCELL_SCALE], delta, 62500l, 1), FW_WIRE_LOADCELL_STATUS_FORCE_MIN,
                       FW_WIRE_LOADCELL_STATUS_FORCE_MAX);
    st.raw_counts = l->count ? l->ring[(uint8_t)(l->head + FW_LC_RING - 1u) % FW_LC_RING] : 0;
    st.saturated = l->saturated;
    st.tared = fw_f32_cmp(d->cfg[FW_P_LOADCELL_OFFSET], FW_F32_ZERO) != 0;
    st.stale = !l->new_sample || d->fault_code == FW_FAULT_SENSOR;
    bench_wire_loadcell0_status_pack(buf, &st, sizeof buf);
    fw_send(d, FW_FUNC_STATUS, buf, BENCH_WIRE_LOADCELL0_STATUS_LENGTH);
    l->new_sample = 0;
}

const FW_ROM fw_class_ops_t fw_ops_loadcell = {
    &fw_class_loadcell, 0, decode, check, apply, init_physics, reset_outputs, safe_state, physics, send_status,
    special_op, 0,
};
