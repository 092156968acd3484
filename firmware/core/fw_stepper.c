/* Motor class as a stepper axis: open loop, the reported position is the step count issued.  Position
   mode steps towards the target at the rate cap (min of the step-rate limit and max_velocity), velocity
   mode at the commanded rate, stopping at the soft limits; a step count beyond a soft limit by
   FW_LIMIT_MARGIN_NM latches POSITION_LIMIT.  Safe state: stepping stops, driver disabled. */
#include <string.h>

#include "bench_wire.h"
#include "fw_class.h"
#include "fw_f32.h"
#include "fw_hal.h"

#define DISABLE 0
#define POSITION 1
#define VELOCITY 2
#define CURRENT 3
#define FW_LIMIT_MARGIN_NM 500000l         /* hard-limit switch 0.5 mm beyond the soft limit (simulator's) */
#define SUPPLY_RAW 2400u                    /* STATUS2.supply_voltage: 24.00 V, the stepper driver's supply */
#define AT_TARGET_NM 20000l                 /* 2e-5 m */
#define AT_SPEED_NM_S 100000l               /* 1e-4 m/s */

static int32_t step_pm(const fw_device_t *d)
{
    int32_t s = d->desc->model[FW_M_STEP_PM];
    return s > 0 ? s : 1;
}

/* STATUS position (1e-7 m) of a step count: one 64-bit multiply and a shift, no division */
static int32_t steps_to_wire(const fw_device_t *d, int32_t steps)
{
    return (int32_t)(((int64_t)steps * d->u.stepper.wire_per_step_q16 + 0x8000) >> 16);
}

/* steps for a length in 1e-7 m (round to nearest) */
static int32_t wire_to_steps(const fw_device_t *d, int32_t wire)
{
    return (int32_t)(((int64_t)wire * d->u.stepper.steps_per_wire_q24 + ((int64_t)1 << 23)) >> 24);
}

static int32_t steps_to_nm(const fw_device_t *d, int32_t steps)
{
    return steps_to_wire(d, steps) * 100;
}

static int decode(const uint8_t *data, uint8_t dlc, fw_command_t *cmd)
{
    struct bench_wire_motor0_command_t *c = &cmd->motor;
    if (dlc != BENCH_WIRE_MOTOR0_COMMAND_LENGTH || bench_wire_motor0_command_unpack(c, data, dlc) != 0
        || !bench_wire_motor0_command_mode_is_in_range(c->mode)) {
        return -1;
    }
    switch (c->mode) {
    case POSITION: return bench_wire_motor0_command_position_setpoint_is_in_range(c->position_setpoint) ? 0 : -1;
    case VELOCITY: return bench_wire_motor0_command_velocity_setpoint_is_in_range(c->velocity_setpoint) ? 0 : -1;
    case CURRENT: return bench_wire_motor0_command_current_setpoint_is_in_range(c->current_setpoint) ? 0 : -1;
    default: return 0;
    }
}

static int check(const fw_device_t *d, const fw_command_t *cmd, uint16_t *detail, uint32_t *value)
{
    const struct bench_wire_motor0_command_t *c = &cmd->motor;
    if (c->mode == CURRENT) {
        *detail = 0;                                  /* a stepper has no current mode */
        *value = fw_fx_to_f32(CURRENT, 1);
        return 1;
    }
    if (c->mode == POSITION) {
        int32_t sp = c->position_setpoint * 100;      /* 1e-7 m -> nm */
        if (fw_below(sp, fw_param(d, FW_P_MOTOR_POSITION_MIN))) {
            *detail = fw_pid(d, FW_P_MOTOR_POSITION_MIN);
            *value = fw_fx_to_f32(sp, 1000000000l);
            return 1;
        }
        if (fw_above(sp, fw_param(d, FW_P_MOTOR_POSITION_MAX))) {
            *detail = fw_pid(d, FW_P_MOTOR_POSITION_MAX);
            *value = fw_fx_to_f32(sp, 1000000000l);
            return 1;
        }
    } else if (c->mode == VELOCITY) {
        int32_t v = c->velocity_setpoint * 100;       /* 1e-7 m/s -> nm/s */
        if (fw_above(v < 0 ? -v : v, fw_param(d, FW_P_MOTOR_MAX_VELOCITY))) {
            *detail = fw_pid(d, FW_P_MOTOR_MAX_VELOCITY);
            *value = fw_fx_to_f32(v, 1000000000l);
            return 1;
        }
    }
    return 0;
}

static void apply(fw_device_t *d, const fw_command_t *cmd, uint32_t t)
{
    fw_stepper_t *s = &d->u.stepper;
    const struct bench_wire_motor0_command_t *c = &cmd->motor;
    (void)t;
    s->seq = c->seq;
    s->mode = c->mode;
    s->stopping = 0;
    s->target = c->mode == POSITION ? c->position_setpoint * 100 : (c->mode == VELOCITY ? c->velocity_setpoint * 100 : 0);
    s->target_steps = c->mode == POSITION ? wire_to_steps(d, c->position_setpoint)
                                          : wire_to_steps(d, c->velocity_setpoint * 1000);   /* millisteps/s */
    fw_hal_stepper_enable(d->index, s->mode != DISABLE);
}

static void init_physics(fw_device_t *d)
{
    fw_stepper_t *s = &d->u.stepper;
    memset(s, 0, sizeof *s);
    /* the step in the wire's 1e-7 m units, both ways, in fixed point (64-bit division once, here) */
    s->wire_per_step_q16 = (int32_t)(((int64_t)step_pm(d) * 65536 + 50000) / 100000);
    s->steps_per_wire_q24 = (int32_t)(((int64_t)100000 * ((int64_t)1 << 24) + step_pm(d) / 2) / step_pm(d));
}

static void reset_outputs(fw_device_t *d)
{
    fw_stepper_t *s = &d->u.stepper;
    s->mode = DISABLE;
    s->target = 0;
    s->seq = 0;
    s->saturated = 0;
    s->at_limit = 0;
    s->frac_usteps = 0;
    s->rate_mhz = 0;
    s->cfg_vmax = -1;                               /* step-domain limits recomputed on the next tick */
}

static void safe_state(fw_device_t *d)
{
    d->u.stepper.mode = DISABLE;
    d->u.stepper.stopping = 1;
    fw_hal_stepper_enable(d->index, 0);
}

static int32_t floor_div(int64_t a, int64_t b)
{
    int64_t q = a / b;
    return (int32_t)((a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q);
}

static int32_t ceil_div(int64_t a, int64_t b)
{
    int64_t q = a / b;
    return (int32_t)((a % b != 0 && ((a < 0) == (b < 0))) ? q + 1 : q);
}

/* the step-domain limits, when max_velocity or the position limits changed */
static void refresh_limits(fw_device_t *d)
{
    fw_stepper_t *s = &d->u.stepper;
    int32_t vmax = fw_param(d, FW_P_MOTOR_MAX_VELOCITY);
    int32_t lo = fw_param(d, FW_P_MOTOR_POSITION_MIN), hi = fw_param(d, FW_P_MOTOR_POSITION_MAX);
    int64_t cap;
    if (vmax == s->cfg_vmax && lo == s->cfg_lo && hi == s->cfg_hi) {
        return;
    }
    s->cfg_vmax = vmax;
    s->cfg_lo = lo;
    s->cfg_hi = hi;
    cap = (int64_t)vmax * 1000000 / step_pm(d);          /* min(step-rate limit, max_velocity / step) */
    if (cap > (int64_t)d->desc->model[FW_M_MAX_STEP_RATE_HZ] * 1000) {
        cap = (int64_t)d->desc->model[FW_M_MAX_STEP_RATE_HZ] * 1000;
    }
    s->cap_mhz = (int32_t)cap;
    /* pos >= hi <=> steps >= ceil(hi / step); pos <= lo <=> steps <= floor(lo / step);
       pos > hi + margin <=> steps > floor(..); pos < lo - margin <=> steps < ceil(..) */
    s->hi_steps = ceil_div((int64_t)hi * 1000, step_pm(d));
    s->lo_steps = floor_div((int64_t)lo * 1000, step_pm(d));
    s->hi_fault_steps = floor_div(((int64_t)hi + FW_LIMIT_MARGIN_NM) * 1000, step_pm(d));
    s->lo_fault_steps = ceil_div(((int64_t)lo - FW_LIMIT_MARGIN_NM) * 1000, step_pm(d));
}

static void physics(fw_device_t *d, uint32_t t, uint32_t dt_us)
{
    fw_stepper_t *s = &d->u.stepper;
    int32_t rate = 0, n = 0, want = 0;
    s->at_limit = 0;
    s->rate_mhz = 0;
    if (s->mode == DISABLE) {
        s->frac_usteps = 0;
        return;
    }
    refresh_limits(d);
    if (s->mode == POSITION) {
        want = s->target_steps - s->steps;
        rate = want > 0 ? s->cap_mhz : (want < 0 ? -s->cap_mhz : 0);
    } else {
        rate = fw_clip(s->target_steps, -s->cap_mhz, s->cap_mhz);
        if ((s->steps >= s->hi_steps && rate > 0) || (s->steps <= s->lo_steps && rate < 0)) {
            rate = 0;
            s->at_limit = 1;
        }
    }
    /* millisteps/s over dt us = 1e-9 step: / 1000 -> 1e-6 step (one 32-bit multiply at the 1 ms tick) */
    s->frac_usteps += dt_us == 1000u ? rate : (int32_t)((int64_t)rate * (int64_t)dt_us / 1000);
    while (s->frac_usteps >= 1000000l) {             /* a few steps per tick at most: no division */
        s->frac_usteps -= 1000000l;
        n++;
    }
    while (s->frac_usteps <= -1000000l) {
        s->frac_usteps += 1000000l;
        n--;
    }
    if (s->mode == POSITION) {
        int32_t aw = want < 0 ? -want : want, clipped = fw_clip(n, -aw, aw);
        s->frac_usteps += (n - clipped) * 1000000l;
        n = clipped;
        if (n == want) {
            s->frac_usteps = 0;
        }
    }
    if (n) {
        s->steps += n;
        fw_hal_stepper_step(d->index, n);
    }
    if (rate != 0 && (s->mode != POSITION || s->target_steps != s->steps || n != 0)) {
        s->rate_mhz = rate;
    }
    if (s->steps > s->hi_fault_steps || s->steps < s->lo_fault_steps) {   /* the hard-limit switch */
        int hi = s->steps > s->hi_fault_steps;
        fw_raise_fault(d, t, FW_FAULT_POSITION_LIMIT, fw_pid(d, hi ? FW_P_MOTOR_POSITION_MAX : FW_P_MOTOR_POSITION_MIN),
                       fw_fx_to_f32(steps_to_nm(d, s->steps), 1000000000l));
    }
}

static void send_status(fw_device_t *d, uint32_t t)
{
    fw_stepper_t *s = &d->u.stepper;
    struct bench_wire_motor0_status_t st;
    struct bench_wire_motor0_status2_t st2;
    uint8_t buf[8];
    int32_t wire = steps_to_wire(d, s->steps), pos = wire * 100, at;
    /* velocity in 1e-7 m/s x 1000: millisteps/s x (1e-7 m per step) */
    int32_t v_wire_k = (int32_t)(((int64_t)s->rate_mhz * s->wire_per_step_q16) >> 16);
    int32_t v_nm_s = v_wire_k / 10;
    int32_t following = s->mode == POSITION ? s->target - pos : 0;
    (void)t;
    st.position = fw_clip(wire, FW_WIRE_MOTOR_STATUS_POSITION_MIN, FW_WIRE_MOTOR_STATUS_POSITION_MAX);
    st.velocity = (int16_t)fw_clip(v_wire_k / 100000, FW_WIRE_MOTOR_STATUS_VELOCITY_MIN, FW_WIRE_MOTOR_STATUS_VELOCITY_MAX);
    st.current = (int16_t)fw_clip(s->mode != DISABLE ? d->desc->model[FW_M_HOLDING_UA] / 1000 : 0,
                                  FW_WIRE_MOTOR_STATUS_CURRENT_MIN, FW_WIRE_MOTOR_STATUS_CURRENT_MAX);
    bench_wire_motor0_status_pack(buf, &st, sizeof buf);
    fw_send(d, FW_FUNC_STATUS, buf, BENCH_WIRE_MOTOR0_STATUS_LENGTH);
    if (s->mode == POSITION) {
        int32_t e = s->target - pos;
        at = (e < 0 ? -e : e) < AT_TARGET_NM && (v_nm_s < 0 ? -v_nm_s : v_nm_s) < AT_SPEED_NM_S;
    } else if (s->mode == VELOCITY) {
        int32_t e = s->target - v_nm_s;
        at = (e < 0 ? -e : e) < AT_SPEED_NM_S;
    } else {
        at = s->mode == DISABLE && v_nm_s == 0;
    }
    st2.mode = s->mode;
    st2.enabled = s->mode != DISABLE;
    st2.at_target = (uint8_t)at;
    st2.limit = s->at_limit;
    st2.saturated = s->saturated;
    st2.following_error = (int16_t)fw_clip(following / 1000, FW_WIRE_MOTOR_STATUS2_FOLLOWING_ERROR_MIN,
                                           FW_WIRE_MOTOR_STATUS2_FOLLOWING_ERROR_MAX);
    st2.supply_voltage = SUPPLY_RAW;
    st2.seq = s->seq;
    bench_wire_motor0_status2_pack(buf, &st2, sizeof buf);
    fw_send(d, FW_FUNC_STATUS2, buf, BENCH_WIRE_MOTOR0_STATUS2_LENGTH);
}

static int accepts(const fw_device_t *d, uint8_t index, uint32_t bits)
{
    if (index == FW_P_MOTOR_POSITION_MIN) {
        return fw_f32_cmp(bits, d->cfg[FW_P_MOTOR_POSITION_MAX]) < 0;
    }
    if (index == FW_P_MOTOR_POSITION_MAX) {
        return fw_f32_cmp(bits, d->cfg[FW_P_MOTOR_POSITION_MIN]) > 0;
    }
    return 1;
}

const FW_ROM fw_class_ops_t fw_ops_motor = {
    &fw_class_motor, 1, decode, check, apply, init_physics, reset_outputs, safe_state, physics, send_status,
    0, accepts,
};
