/* SMA current driver: a current setpoint to the driver stage (HAL), refused above max_current; the
   measured temperature above overtemp_limit latches OVER_TEMPERATURE and switches the current off.
   Safe state: current off. */
#include "bench_wire.h"
#include "fw_class.h"
#include "fw_f32.h"
#include "fw_hal.h"

static int decode(const uint8_t *data, uint8_t dlc, fw_command_t *cmd)
{
    struct bench_wire_sma0_command_t *c = &cmd->sma;
    if (dlc != BENCH_WIRE_SMA0_COMMAND_LENGTH || bench_wire_sma0_command_unpack(c, data, dlc) != 0) {
        return -1;
    }
    return bench_wire_sma0_command_current_setpoint_is_in_range(c->current_setpoint)
           && bench_wire_sma0_command_enable_is_in_range(c->enable) ? 0 : -1;
}

static int check(const fw_device_t *d, const fw_command_t *cmd, uint16_t *detail, uint32_t *value)
{
    int32_t sp = (int32_t)cmd->sma.current_setpoint * 100;          /* 1e-4 A -> uA */
    if (fw_above(sp, fw_param(d, FW_P_SMA_MAX_CURRENT))) {
        *detail = fw_pid(d, FW_P_SMA_MAX_CURRENT);
        *value = fw_fx_to_f32(sp, 1000000l);
        return 1;
    }
    return 0;
}

static void output(fw_device_t *d)
{
    fw_sma_t *s = &d->u.sma;
    fw_hal_sma_output(d->index, s->enabled ? s->setpoint_ua : 0, fw_param(d, FW_P_SMA_MAX_DUTY));
}

static void apply(fw_device_t *d, const fw_command_t *cmd, uint32_t t)
{
    fw_sma_t *s = &d->u.sma;
    (void)t;
    s->enabled = cmd->sma.enable != 0;
    s->setpoint_ua = s->enabled ? (int32_t)cmd->sma.current_setpoint * 100 : 0;
    output(d);
}

static void init_physics(fw_device_t *d)
{
    fw_sma_meas_t m;
    fw_hal_sma_measure(d->index, &m);
    d->u.sma.temperature_mdegc = m.temperature_mdegc;
}

static void reset_outputs(fw_device_t *d)
{
    fw_sma_t *s = &d->u.sma;
    s->setpoint_ua = 0;
    s->enabled = 0;
    s->limited = 0;
    s->duty_ppm = 0;
}

static void safe_state(fw_device_t *d)
{
    d->u.sma.enabled = 0;
    d->u.sma.setpoint_ua = 0;
    output(d);
}

static void physics(fw_device_t *d, uint32_t t, uint32_t dt_us)
{
    fw_sma_t *s = &d->u.sma;
    fw_sma_meas_t m;
    (void)dt_us;
    output(d);
    fw_hal_sma_measure(d->index, &m);
    s->current_ua = m.current_ua;
    s->duty_ppm = m.duty_ppm;
    s->temperature_mdegc = m.temperature_mdegc;
    s->limited = m.limited;
    if (s->temperature_mdegc > fw_param(d, FW_P_SMA_OVERTEMP_LIMIT)) {
        fw_raise_fault(d, t, FW_FAULT_OVER_TEMPERATURE, fw_pid(d, FW_P_SMA_OVERTEMP_LIMIT),
                       fw_fx_to_f32(s->temperature_mdegc, 1000));
        s->current_ua = 0;
        s->duty_ppm = 0;
    }
}

static void send_status(fw_device_t *d, uint32_t t)
{
    fw_sma_t *s = &d->u.sma;
    struct bench_wire_sma0_status_t st;
    uint8_t buf[8];
    int32_t temp = s->temperature_mdegc;
    (void)t;
    st.current = (uint16_t)fw_clip((s->current_ua + 50) / 100, FW_WIRE_SMA_STATUS_CURRENT_MIN, FW_WIRE_SMA_STATUS_CURRENT_MAX);
    st.duty = (uint16_t)fw_clip((s->duty_ppm + 50) / 100, FW_WIRE_SMA_STATUS_DUTY_MIN, FW_WIRE_SMA_STATUS_DUTY_MAX);
    st.temperature = (int16_t)fw_clip((temp >= 0 ? temp + 10 : temp - 10) / 20, FW_WIRE_SMA_STATUS_TEMPERATURE_MIN,
                                      FW_WIRE_SMA_STATUS_TEMPERATURE_MAX);
    st.enabled = s->enabled;
    st.overtemp = temp > fw_param(d, FW_P_SMA_OVERTEMP_LIMIT) || d->fault_code == FW_FAULT_OVER_TEMPERATURE;
    st.limited = s->limited;
    bench_wire_sma0_status_pack(buf, &st, sizeof buf);
    fw_send(d, FW_FUNC_STATUS, buf, BENCH_WIRE_SMA0_STATUS_LENGTH);
}

const FW_ROM fw_class_ops_t fw_ops_sma = {
    &fw_class_sma, 1, decode, check, apply, init_physics, reset_outputs, safe_state, physics, send_status, 0, 0,
};
