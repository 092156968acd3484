/* Lock servo (hobby servo, no position feedback): the firmware drives the horn to the locked or unlocked
   angle and tracks its angle at the servo's known speed; a move not finished within lock_timeout latches
   LOCK_TIMEOUT.  Safe state: holds its position, unpowered in place. */
#include "bench_wire.h"
#include "fw_class.h"
#include "fw_f32.h"
#include "fw_hal.h"

#define LOCKED_WITHIN_URAD 20000l      /* 0.02 rad of the locked angle reads as locked */

static int decode(const uint8_t *data, uint8_t dlc, fw_command_t *cmd)
{
    if (dlc != BENCH_WIRE_LOCK0_COMMAND_LENGTH || bench_wire_lock0_command_unpack(&cmd->lock, data, dlc) != 0) {
        return -1;
    }
    return bench_wire_lock0_command_lock_is_in_range(cmd->lock.lock) ? 0 : -1;
}

static int check(const fw_device_t *d, const fw_command_t *cmd, uint16_t *detail, uint32_t *value)
{
    (void)d; (void)cmd; (void)detail; (void)value;
    return 0;
}

static int moving(const fw_lock_t *l)
{
    return l->powered && l->target_urad != l->position_urad;
}

static void apply(fw_device_t *d, const fw_command_t *cmd, uint32_t t)
{
    fw_lock_t *l = &d->u.lock;
    l->commanded = cmd->lock.lock != 0;
    l->target_urad = d->desc->model[l->commanded ? FW_M_LOCKED_URAD : FW_M_UNLOCKED_URAD];
    l->powered = 1;
    l->timing = 1;
    l->move_started = t;
    fw_hal_servo(d->index, l->target_urad, 1);
}

static void init_physics(fw_device_t *d)
{
    d->u.lock.position_urad = d->desc->model[FW_M_UNLOCKED_URAD];
}

static void reset_outputs(fw_device_t *d)
{
    fw_lock_t *l = &d->u.lock;
    l->commanded = 0;
    l->target_urad = l->position_urad;
    l->timing = 0;
    l->powered = 0;
}

static void safe_state(fw_device_t *d)
{
    fw_lock_t *l = &d->u.lock;
    l->powered = 0;
    l->target_urad = l->position_urad;
    l->timing = 0;
    fw_hal_servo(d->index, l->position_urad, 0);
}

static void physics(fw_device_t *d, uint32_t t, uint32_t dt_us)
{
    fw_lock_t *l = &d->u.lock;
    int32_t step, err;
    if (!moving(l)) {
        l->timing = 0;
        return;
    }
    step = (int32_t)((int64_t)d->desc->model[FW_M_SPEED_URAD_S] * dt_us / 1000000);
    err = l->target_urad - l->position_urad;
    l->position_urad += fw_clip(err, -step, step);
    if (l->timing && (int32_t)(t - l->move_started) > fw_param(d, FW_P_LOCK_LOCK_TIMEOUT) && moving(l)) {
        fw_raise_fault(d, t, FW_FAULT_LOCK_TIMEOUT, fw_pid(d, FW_P_LOCK_LOCK_TIMEOUT),
                       fw_fx_to_f32(l->position_urad, 1000000l));
    }
}

static void send_status(fw_device_t *d, uint32_t t)
{
    fw_lock_t *l = &d->u.lock;
    struct bench_wire_lock0_status_t st;
    uint8_t buf[8];
    int32_t p = l->position_urad, off = p - d->desc->model[FW_M_LOCKED_URAD];
    (void)t;
    st.position = (int16_t)fw_clip((p >= 0 ? p + 50 : p - 50) / 100, FW_WIRE_LOCK_STATUS_POSITION_MIN,
                                   FW_WIRE_LOCK_STATUS_POSITION_MAX);
    st.locked = (off < 0 ? -off : off) < LOCKED_WITHIN_URAD;
    st.moving = (uint8_t)moving(l);
    st.commanded = l->commanded;
    bench_wire_lock0_status_pack(buf, &st, sizeof buf);
    fw_send(d, FW_FUNC_STATUS, buf, BENCH_WIRE_LOCK0_STATUS_LENGTH);
}

const FW_ROM fw_class_ops_t fw_ops_lock = {
    &fw_class_lock, 1, decode, check, apply, init_physics, reset_outputs, safe_state, physics, send_status, 0, 0,
};
