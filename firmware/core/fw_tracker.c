/* Position tracker node: one STATUS per marker at the status period while streaming. */
#include "bench_wire.h"
#include "fw_class.h"
#include "fw_hal.h"

#define TRACKER_RANGE_UM 3200000l     /* |coordinate| < 3.2 m fits the wire */

static int decode(const uint8_t *data, uint8_t dlc, fw_command_t *cmd)
{
    if (dlc != BENCH_WIRE_TRACKER0_COMMAND_LENGTH || bench_wire_tracker0_command_unpack(&cmd->tracker, data, dlc)) {
        return -1;
    }
    return bench_wire_tracker0_command_streaming_is_in_range(cmd->tracker.streaming) ? 0 : -1;
}

static int check(const fw_device_t *d, const fw_command_t *cmd, uint16_t *detail, uint32_t *value)
{
    (void)d; (void)cmd; (void)detail; (void)value;
    return 0;
}

static void apply(fw_device_t *d, const fw_command_t *cmd, uint32_t t)
{
    (void)t;
    d->u.tracker.streaming = cmd->tracker.streaming != 0;
}

static void init_physics(fw_device_t *d)
{
    (void)d;
}

static void reset_outputs(fw_device_t *d)
{
    d->u.tracker.streaming = d->desc->model[FW_M_STREAM_ON_BOOT] != 0;
}

static void safe_state(fw_device_t *d)
{
    (void)d;
}

static void physics(fw_device_t *d, uint32_t t, uint32_t dt_us)
{
    (void)d; (void)t; (void)dt_us;
}

static int16_t wire(int32_t um)
{
    return (int16_t)((um >= 0 ? um + 50 : um - 50) / 100);
}

static void send_status(fw_device_t *d, uint32_t t)
{
    struct bench_wire_tracker0_status_t st;
    uint8_t buf[8], k;
    int32_t p[3];
    (void)t;
    if (!d->u.tracker.streaming) {
        return;
    }
    for (k = 0; k < (uint8_t)d->desc->model[FW_M_MARKERS] && k < 16u; k++) {
        int valid = fw_hal_tracker_marker(d->index, k, p);
        uint8_t i;
        for (i = 0; i < 3; i++) {
            if (p[i] <= -TRACKER_RANGE_UM || p[i] >= TRACKER_RANGE_UM) {
                valid = 0;
            }
        }
        st.marker = k;
        st.valid = (uint8_t)(valid != 0);
        st.x = valid ? wire(p[0]) : 0;
        st.y = valid ? wire(p[1]) : 0;
        st.z = valid ? wire(p[2]) : 0;
        bench_wire_tracker0_status_pack(buf, &st, sizeof buf);
        fw_send(d, FW_FUNC_STATUS, buf, BENCH_WIRE_TRACKER0_STATUS_LENGTH);
    }
}

const FW_ROM fw_class_ops_t fw_ops_tracker = {
    &fw_class_tracker, 0, decode, check, apply, init_physics, reset_outputs, safe_state, physics, send_status, 0, 0,
};
