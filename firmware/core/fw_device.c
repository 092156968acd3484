/* The common device firmware and the board: routing, decoding checks, state machine, watchdog,
   heartbeat/status periods, configuration requests (see fw_device.h). */
#include <string.h>

#include "bench_wire.h"
#include "fw_class.h"
#include "fw_device.h"
#include "fw_f32.h"
#include "fw_hal.h"

fw_board_t fw_board;

static const FW_ROM fw_class_ops_t *ops_of(uint8_t class_id)
{
    switch (class_id) {
    case FW_CLASS_MOTOR: return &fw_ops_motor;
    case FW_CLASS_LOADCELL: return &fw_ops_loadcell;
    case FW_CLASS_SMA: return &fw_ops_sma;
    case FW_CLASS_LOCK: return &fw_ops_lock;
    case FW_CLASS_TRACKER: return &fw_ops_tracker;
    default: return 0;
    }
}

#define OPS(d) ((d)->ops)
#define AFTER(a, b) ((int32_t)((a) - (b)) >= 0)   /* time a at or after time b (wrap-safe) */

/* -- helpers ------------------------------------------------------------------------------------- */
int32_t fw_clip(int32_t v, int32_t lo, int32_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static int32_t iabs32(int32_t v)
{
    return v < 0 ? -v : v;
}

int fw_above(int32_t value, int32_t limit)
{
    return value > limit + iabs32(limit) / 1000000;
}

int fw_below(int32_t value, int32_t limit)
{
    return value < limit - iabs32(limit) / 1000000;
}

int32_t fw_param(const fw_device_t *d, uint8_t index)
{
    return d->fx[index];
}

uint8_t fw_pid(const fw_device_t *d, uint8_t index)
{
    return d->cls->params[index].id;
}

void fw_set_param_bits(fw_device_t *d, uint8_t index, uint32_t bits)
{
    int32_t mult = d->cls->params[index].fx_mult;
    d->cfg[index] = bits;
    d->fx[index] = mult ? fw_f32_to_fx(bits, mult) : 0;
}

static int param_index(const fw_device_t *d, uint8_t pid)
{
    uint8_t i;
    for (i = 0; i < d->cls->n_params; i++) {
        if (d->cls->params[i].id == pid) {
            return i;
        }
    }
    return -1;
}

void fw_send(const fw_device_t *d, uint8_t function, const uint8_t *data, uint8_t dlc)
{
    fw_frame_t f;
    f.id = ((uint32_t)function << FW_FUNCTION_SHIFT) | ((uint32_t)d->desc->class_id << FW_CLASS_SHIFT)
           | d->desc->node;
    f.dlc = dlc;
    f.flags = 0;
    memset(f.data, 0, sizeof f.data);
    memcpy(f.data, data, dlc);
    (void)fw_hal_send(&f);
}

/* EMCY, CONFIG_RESP and HEARTBEAT share one layout in every class: packed with the motor's code */
void fw_emcy(fw_device_t *d, uint8_t code, uint16_t detail, uint32_t value_bits)
{
    struct bench_wire_motor0_emcy_t m;
    uint8_t buf[8];
    m.fault_code = code;
    m.state = d->state;
    m.detail = detail;
    memcpy(&m.value, &value_bits, 4);
    bench_wire_motor0_emcy_pack(buf, &m, sizeof buf);
    fw_send(d, FW_FUNC_EMCY, buf, BENCH_WIRE_MOTOR0_EMCY_LENGTH);
}

static void set_state(fw_device_t *d, uint32_t t, uint8_t state)
{
    if (state == d->state) {
        return;
    }
    d->state = state;
    if (state != FW_STATE_OPERATIONAL) {
        OPS(d)->safe_state(d);
    } else {
        d->last_host_t = t;
    }
}

void fw_raise_fault(fw_device_t *d, uint32_t t, uint8_t code, uint16_t detail, uint32_t value_bits)
{
    if (FW_FAULT_LATCHING_MASK & (1u << code)) {
        if (d->state == FW_STATE_FAULT) {
            return;
        }
        d->fault_code = code;
        set_state(d, t, FW_STATE_FAULT);
    }
    fw_emcy(d, code, detail, value_bits);
}

static void send_heartbeat(fw_device_t *d)
{
    struct bench_wire_motor0_heartbeat_t m;
    uint8_t buf[8];
    m.state = d->state;
    m.fault_code = d->fault_code;
    m.counter = d->hb_counter;
    m.rx_errors = (uint8_t)(d->rx_errors > 255u ? 255u : d->rx_errors);
    bench_wire_motor0_heartbeat_pack(buf, &m, sizeof buf);
    fw_send(d, FW_FUNC_HEARTBEAT, buf, BENCH_WIRE_MOTOR0_HEARTBEAT_LENGTH);
    d->hb_counter = (uint8_t)(d->hb_counter + 1u);
}

/* -- lifecycle ------------------------------------------------------------------------------------ */
static void load_power_on_config(fw_device_t *d)
{
    uint8_t i;
    for (i = 0; i < d->cls->n_params; i++) {
        fw_set_param_bits(d, i, i < 3 ? d->desc->period_bits[i] : d->cls->params[i].default_bits);
    }
    for (i = 0; i < d->desc->n_init; i++) {
        fw_set_param_bits(d, d->desc->init[i].index, d->desc->init[i].bits);
    }
}

static void boot(fw_device_t *d, uint32_t t)
{
    load_power_on_config(d);
    d->state = FW_STATE_BOOT;
    d->fault_code = 0;
    d->hb_counter = 0;
    d->rx_errors = 0;
    d->boot_t = t;
    d->last_host_t = t;
    if (d->boots < 0xFFFFu) {
        d->boots++;
    }
    OPS(d)->reset_outputs(d);
    OPS(d)->safe_state(d);
    send_heartbeat(d);
}

static void finish_boot(fw_device_t *d, uint32_t t)
{
    d->state = FW_STATE_PREOP;
    d->next_hb_t = t;
    d->next_status_t = t;
    if (d->boots > 1u) {
        fw_emcy(d, FW_FAULT_REBOOTED, (uint16_t)(d->boots - 1u), FW_F32_NAN);
    }
}

void fw_board_init(const FW_ROM fw_device_desc_t *descs, uint8_t n, uint32_t now)
{
    uint8_t i;
    memset(&fw_board, 0, sizeof fw_board);
    fw_board.n = n > FW_MAX_DEVICES ? FW_MAX_DEVICES : n;
    for (i = 0; i < fw_board.n; i++) {
        fw_device_t *d = &fw_board.dev[i];
        d->desc = &descs[i];
        d->index = i;
        d->ops = ops_of(descs[i].class_id);
        d->cls = OPS(d)->table;
        load_power_on_config(d);
        OPS(d)->init_physics(d);
        boot(d, now);
    }
}

/* -- receive -------------------------------------------------------------------------------------- */
static void on_malformed(fw_device_t *d, uint32_t t)
{
    if (d->rx_errors < 0xFFFFu) {
        d->rx_errors++;
    }
    if (d->state != FW_STATE_BOOT
        && (!d->malformed_emcy_sent || AFTER(t, d->last_malformed_emcy_t + FW_MALFORMED_EMCY_INTERVAL_US))) {
        d->malformed_emcy_sent = 1;
        d->last_malformed_emcy_t = t;
        fw_emcy(d, FW_FAULT_MALFORMED_FRAME, d->rx_errors, FW_F32_NAN);
    }
}

static void on_nmt(fw_device_t *d, uint32_t t, uint8_t command)
{
    if (d->state == FW_STATE_BOOT) {
        return;
    }
    d->last_host_t = t;
    switch (command) {
    case FW_NMT_START:
        if (d->state == FW_STATE_PREOP || d->state == FW_STATE_STOPPED) {
            set_state(d, t, FW_STATE_OPERATIONAL);
        }
        break;
    case FW_NMT_STOP:
        if (d->state != FW_STATE_FAULT) {
            set_state(d, t, FW_STATE_STOPPED);
        }
        break;
    case FW_NMT_PREOP:
        if (d->state == FW_STATE_OPERATIONAL || d->state == FW_STATE_STOPPED) {
            set_state(d, t, FW_STATE_PREOP);
        }
        break;
    case FW_NMT_RESET:
        boot(d, t);
        break;
    case FW_NMT_CLEAR_FAULT:
        if (d->state == FW_STATE_FAULT) {
            d->fault_code = 0;
            set_state(d, t, FW_STATE_PREOP);
        }
        break;
    default:
        break;
    }
}

static void on_command(fw_device_t *d, uint32_t t, const fw_command_t *cmd)
{
    uint16_t detail = 0;
    uint32_t value = FW_F32_NAN;
    if (d->state == FW_STATE_BOOT) {
        return;
    }
    d->last_host_t = t;
    if (d->state != FW_STATE_OPERATIONAL) {
        fw_emcy(d, FW_FAULT_WRONG_STATE, d->state, FW_F32_NAN);
        return;
    }
    if (OPS(d)->check(d, cmd, &detail, &value)) {
        fw_emcy(d, FW_FAULT_OUT_OF_RANGE, detail, value);
        return;
    }
    OPS(d)->apply(d, cmd, t);
}

static void param_changed(fw_device_t *d, uint32_t t, uint8_t index)
{
    if (d->state == FW_STATE_BOOT) {
        return;
    }
    if (index == FW_P_HEARTBEAT_PERIOD) {
        d->next_hb_t = t + (uint32_t)d->fx[index];
    } else if (index == FW_P_STATUS_PERIOD) {
        d->next_status_t = t + (uint32_t)d->fx[index];
    }
}

static int in_range(const FW_ROM fw_param_t *p, uint32_t bits)
{
    return fw_f32_cmp(bits, p->min_bits) >= 0 && fw_f32_cmp(bits, p->max_bits) <= 0;
}

static void on_config_request(fw_device_t *d, uint32_t t, const struct bench_wire_motor0_config_req_t *req)
{
    struct bench_wire_motor0_config_resp_t resp;
    uint8_t buf[8];
    uint32_t value, out = 0;
    uint8_t result = FW_RESULT_OK;
    uint8_t configurable = d->state == FW_STATE_PREOP || d->state == FW_STATE_STOPPED || d->state == FW_STATE_FAULT;
    int idx = param_index(d, req->param);
    uint8_t i;
    if (d->state == FW_STATE_BOOT) {
        return;
    }
    d->last_host_t = t;
    memcpy(&value, &req->value, 4);
    switch (req->op) {
    case FW_OP_READ:
        if (idx < 0) {
            result = FW_RESULT_UNKNOWN_PARAM;
        } else {
            out = d->cfg[idx];
        }
        break;
    case FW_OP_WRITE:
        if (idx < 0) {
            result = FW_RESULT_UNKNOWN_PARAM;
        } else if (!d->cls->params[idx].writable) {
            result = FW_RESULT_READ_ONLY;
            out = d->cfg[idx];
        } else if (!configurable) {
            result = FW_RESULT_WRONG_STATE;
            out = d->cfg[idx];
        } else if (!in_range(&d->cls->params[idx], value)
                   || (OPS(d)->accepts && !OPS(d)->accepts(d, (uint8_t)idx, value))) {
            result = FW_RESULT_OUT_OF_RANGE;
            out = d->cfg[idx];
        } else {
            fw_set_param_bits(d, (uint8_t)idx, value);
            param_changed(d, t, (uint8_t)idx);
            out = value;
        }
        break;
    case FW_OP_RESTORE_DEFAULTS:
        if (!configurable) {
            result = FW_RESULT_WRONG_STATE;
        } else {
            for (i = 0; i < d->cls->n_params; i++) {
                fw_set_param_bits(d, i, i < 3 ? d->desc->period_bits[i] : d->cls->params[i].default_bits);
            }
            for (i = 0; i < d->cls->n_params; i++) {
                param_changed(d, t, i);
            }
        }
        break;
    case FW_OP_TARE:
    case FW_OP_CALIBRATE:
        if (OPS(d)->special_op) {
            result = OPS(d)->special_op(d, req->op, value, &out);
        } else {
            result = FW_RESULT_UNKNOWN_OP;
        }
        break;
    default:
        result = FW_RESULT_UNKNOWN_OP;
        break;
    }
    if (!fw_f32_is_finite(out)) {
        out = 0;
    }
    resp.op = req->op;
    resp.param = req->param;
    resp.seq = req->seq;
    resp.result = result;
    memcpy(&resp.value, &out, 4);
    bench_wire_motor0_config_resp_pack(buf, &resp, sizeof buf);
    fw_send(d, FW_FUNC_CONFIG_RESP, buf, BENCH_WIRE_MOTOR0_CONFIG_RESP_LENGTH);
}

/* float32 signals on the wire: finite and within the DBC's +-3.4e38 (the codec's decode check) */
static int f32_signal_ok(uint32_t bits)
{
    return fw_f32_is_finite(bits) && (bits & 0x7FFFFFFFul) <= (FW_F32_WIRE_MAX_BITS & 0x7FFFFFFFul);
}

static int decode_config_req(const fw_frame_t *f, struct bench_wire_motor0_config_req_t *req)
{
    uint32_t bits;
    if (f->dlc != BENCH_WIRE_MOTOR0_CONFIG_REQ_LENGTH
        || bench_wire_motor0_config_req_unpack(req, f->data, f->dlc) != 0
        || !bench_wire_motor0_config_req_op_is_in_range(req->op)) {
        return -1;
    }
    memcpy(&bits, &req->value, 4);
    return f32_signal_ok(bits) ? 0 : -1;
}

/* payload length of each device-to-host kind (a frame of such a kind sent to the device is ignored when
   its length is right and counted as malformed otherwise) */
static int8_t device_kind_length(const fw_device_t *d, uint8_t function)
{
    switch (function) {
    case FW_FUNC_EMCY: return BENCH_WIRE_MOTOR0_EMCY_LENGTH;
    case FW_FUNC_CONFIG_RESP: return BENCH_WIRE_MOTOR0_CONFIG_RESP_LENGTH;
    case FW_FUNC_HEARTBEAT: return BENCH_WIRE_MOTOR0_HEARTBEAT_LENGTH;
    case FW_FUNC_STATUS:
        switch (d->desc->class_id) {
        case FW_CLASS_MOTOR: return BENCH_WIRE_MOTOR0_STATUS_LENGTH;
        case FW_CLASS_LOADCELL: return BENCH_WIRE_LOADCELL0_STATUS_LENGTH;
        case FW_CLASS_SMA: return BENCH_WIRE_SMA0_STATUS_LENGTH;
        case FW_CLASS_LOCK: return BENCH_WIRE_LOCK0_STATUS_LENGTH;
        default: return BENCH_WIRE_TRACKER0_STATUS_LENGTH;
        }
    case FW_FUNC_STATUS2:
        return d->cls->has_status2 ? (int8_t)BENCH_WIRE_MOTOR0_STATUS2_LENGTH : (int8_t)-1;
    default:
        return -1;
    }
}

static void all_malformed(uint32_t t)
{
    uint8_t i;
    for (i = 0; i < fw_board.n; i++) {
        on_malformed(&fw_board.dev[i], t);
    }
}

static void receive_host(const fw_frame_t *f, uint32_t now)
{
    uint8_t i;
    if (f->id == FW_HOST_HEARTBEAT_ID) {
        struct bench_wire_host_heartbeat_t hb;
        if (f->dlc != BENCH_WIRE_HOST_HEARTBEAT_LENGTH || bench_wire_host_heartbeat_unpack(&hb, f->data, f->dlc)
            || !bench_wire_host_heartbeat_state_is_in_range(hb.state)) {
            all_malformed(now);
            return;
        }
        for (i = 0; i < fw_board.n; i++) {
            if (fw_board.dev[i].state != FW_STATE_BOOT) {
                fw_board.dev[i].last_host_t = now;
            }
        }
    } else {
        struct bench_wire_host_nmt_t nmt;
        if (f->dlc != BENCH_WIRE_HOST_NMT_LENGTH || bench_wire_host_nmt_unpack(&nmt, f->data, f->dlc)
            || !bench_wire_host_nmt_command_is_in_range(nmt.command)
            || !bench_wire_host_nmt_target_class_is_in_range(nmt.target_class)) {
            all_malformed(now);
            return;
        }
        for (i = 0; i < fw_board.n; i++) {
            fw_device_t *d = &fw_board.dev[i];
            if ((nmt.target_class == 0 || nmt.target_class == d->desc->class_id)
                && (nmt.target_node == 255 || nmt.target_node == d->desc->node)) {
                on_nmt(d, now, nmt.command);
            }
        }
    }
}

static fw_device_t *device_at(uint8_t class_id, uint8_t node)
{
    uint8_t i;
    for (i = 0; i < fw_board.n; i++) {
        if (fw_board.dev[i].desc->class_id == class_id && fw_board.dev[i].desc->node == node) {
            return &fw_board.dev[i];
        }
    }
    return 0;
}

void fw_board_receive(const fw_frame_t *f, uint32_t now)
{
    uint32_t id = f->id;
    uint8_t function, class_id;
    fw_device_t *d;
    int8_t len;
    int bad = (f->flags & (FW_FRAME_EXTENDED | FW_FRAME_REMOTE)) != 0 || f->dlc > 8u;
    if (id == FW_HOST_NMT_ID || id == FW_HOST_HEARTBEAT_ID) {
        /* (an extended frame with a host id is malformed for every device, as the simulator counts it) */
        if (bad) {
            all_malformed(now);
        } else {
            receive_host(f, now);
        }
        return;
    }
    id &= 0x7FFu;
    function = (uint8_t)(id >> FW_FUNCTION_SHIFT);
    class_id = (uint8_t)((id >> FW_CLASS_SHIFT) & ((1u << (FW_FUNCTION_SHIFT - FW_CLASS_SHIFT)) - 1u));
    d = device_at(class_id, (uint8_t)(id & FW_NODE_MASK));
    if (d == 0) {
        return;                                  /* not on this board */
    }
    if (bad) {
        on_malformed(d, now);
        return;
    }
    if (function == FW_FUNC_COMMAND) {
        fw_command_t cmd;
        if (OPS(d)->decode(f->data, f->dlc, &cmd) != 0) {
            on_malformed(d, now);
        } else {
            on_command(d, now, &cmd);
        }
        return;
    }
    if (function == FW_FUNC_CONFIG_REQ) {
        struct bench_wire_motor0_config_req_t req;
        if (decode_config_req(f, &req) != 0) {
            on_malformed(d, now);
        } else {
            on_config_request(d, now, &req);
        }
        return;
    }
    len = device_kind_length(d, function);
    if (len < 0 || f->dlc != (uint8_t)len) {
        on_malformed(d, now);
    }
}

/* -- time ----------------------------------------------------------------------------------------- */
static uint32_t next_slot(uint32_t scheduled, uint32_t period, uint32_t now)
{
    uint32_t nxt = scheduled + period;
    if (!AFTER(nxt, now + 1u)) {
        nxt = now + period;                       /* missed slots are skipped, not burst */
    }
    return nxt;
}

static void tick_device(fw_device_t *d, uint32_t t, uint32_t dt)
{
    if (d->state == FW_STATE_BOOT) {
        if (!AFTER(t, d->boot_t + FW_BOOT_TIME_US)) {
            return;
        }
        finish_boot(d, t);
    }
    OPS(d)->physics(d, t, dt);
    if (d->state == FW_STATE_OPERATIONAL
        && (int32_t)(t - d->last_host_t) > fw_param(d, FW_P_WATCHDOG_TIMEOUT)) {
        fw_raise_fault(d, t, FW_FAULT_WATCHDOG, 0, fw_fx_to_f32((int32_t)(t - d->last_host_t), 1000000));
    }
    if (AFTER(t, d->next_status_t)) {
        d->next_status_t = next_slot(d->next_status_t, (uint32_t)fw_param(d, FW_P_STATUS_PERIOD), t);
        OPS(d)->send_status(d, t);
    }
    if (AFTER(t, d->next_hb_t)) {
        d->next_hb_t = next_slot(d->next_hb_t, (uint32_t)fw_param(d, FW_P_HEARTBEAT_PERIOD), t);
        send_heartbeat(d);
    }
}

static uint32_t last_tick;
static uint8_t ticked;

void fw_board_tick(uint32_t now)
{
    uint8_t i, pass;
    uint32_t dt = ticked ? now - last_tick : 0u;
    ticked = 1;
    last_tick = now;
    for (pass = 0; pass < 2; pass++) {            /* actuators first, then the sensors that see them */
        for (i = 0; i < fw_board.n; i++) {
            fw_device_t *d = &fw_board.dev[i];
            if (OPS(d)->is_actuator == (pass == 0)) {
                tick_device(d, now, dt);
            }
        }
    }
}
