/* What each device class provides to the common firmware (fw_device.c). */
#ifndef FW_CLASS_H
#define FW_CLASS_H

#include "bench_wire.h"
#include "fw_device.h"

typedef union {
    struct bench_wire_motor0_command_t motor;
    struct bench_wire_loadcell0_command_t loadcell;
    struct bench_wire_sma0_command_t sma;
    struct bench_wire_lock0_command_t lock;
    struct bench_wire_tracker0_command_t tracker;
} fw_command_t;

typedef struct fw_class_ops {
    const FW_ROM fw_class_t *table;
    uint8_t is_actuator;
    /* 0 when the COMMAND payload decodes and every signal is in its DBC range */
    int (*decode)(const uint8_t *data, uint8_t dlc, fw_command_t *cmd);
    /* 1 (with the EMCY detail and SI value) when the command violates a configured limit */
    int (*check)(const fw_device_t *d, const fw_command_t *cmd, uint16_t *detail, uint32_t *value_bits);
    void (*apply)(fw_device_t *d, const fw_command_t *cmd, uint32_t t);
    void (*init_physics)(fw_device_t *d);       /* once, at power-on */
    void (*reset_outputs)(fw_device_t *d);      /* every boot */
    void (*safe_state)(fw_device_t *d);
    void (*physics)(fw_device_t *d, uint32_t t, uint32_t dt_us);
    void (*send_status)(fw_device_t *d, uint32_t t);
    /* TARE / CALIBRATE (NULL: UNKNOWN_OP); returns the result, *out = the value now in force */
    uint8_t (*special_op)(fw_device_t *d, uint8_t op, uint32_t value_bits, uint32_t *out);
    /* cross-parameter checks (NULL: every in-range value is accepted) */
    int (*accepts)(const fw_device_t *d, uint8_t index, uint32_t bits);
} fw_class_ops_t;

extern const FW_ROM fw_class_ops_t fw_ops_motor, fw_ops_loadcell, fw_ops_sma, fw_ops_lock, fw_ops_tracker;

#endif
