/* A board's device nodes: the common firmware (state machine, heartbeat, status, watchdog, limits,
   configuration requests, malformed-frame counting) and the class behaviours, all in fixed point.

   State machine (protocol/devices.toml [states], [nmt_commands]):
       power-on / RESET -> BOOT --(FW_BOOT_TIME_US)--> PREOP --START--> OPERATIONAL <--STOP/START--> STOPPED
       any --latching fault--> FAULT (safe state) --CLEAR_FAULT--> PREOP
   The watchdog runs in OPERATIONAL: no host heartbeat and no frame addressed to the device within
   watchdog_timeout latches FAULT WATCHDOG (EMCY, safe state). */
#ifndef FW_DEVICE_H
#define FW_DEVICE_H

#include <stdint.h>
#include "fw_frame.h"
#include "fw_rom.h"
#include "fw_tables.h"

#ifndef FW_MAX_DEVICES
#define FW_MAX_DEVICES 10
#endif
#ifndef FW_LC_RING
#define FW_LC_RING 64          /* load-cell samples kept (the simulator keeps max(64, tare_samples)) */
#endif
#define FW_MODEL_WORDS 3

/* model words per class (the build's constants, from the bench entry's [devices.model]) */
#define FW_M_STEP_PM 0           /* stepper: carriage travel per step, pm */
#define FW_M_MAX_STEP_RATE_HZ 1  /* stepper: step-rate limit, steps/s */
#define FW_M_HOLDING_UA 2        /* stepper: coil current while enabled, uA */
#define FW_M_SPEED_URAD_S 0      /* lock: servo speed, urad/s */
#define FW_M_UNLOCKED_URAD 1     /* lock: unlocked horn angle, urad */
#define FW_M_LOCKED_URAD 2       /* lock: locked horn angle, urad */
#define FW_M_TARE_SAMPLES 0      /* loadcell: samples averaged by TARE / CALIBRATE */
#define FW_M_MARKERS 0           /* tracker: markers streamed */
#define FW_M_STREAM_ON_BOOT 1    /* tracker: 1 = streams once powered */

typedef struct {
    uint8_t index;
    uint32_t bits;
} fw_param_init_t;

/* What the build knows of one device: class, node, the bench entry's periods and power-on
   configuration (float32 bits, by parameter index), and its model constants. */
typedef struct {
    uint8_t class_id;
    uint8_t node;
    uint8_t n_init;
    uint32_t period_bits[3];              /* heartbeat_period, status_period, watchdog_timeout */
    fw_param_init_t init[FW_MAX_PARAMS];
    int32_t model[FW_MODEL_WORDS];
} fw_device_desc_t;

typedef struct {
    uint8_t mode, seq, saturated, at_limit, stopping;
    int32_t target;           /* nm (POSITION) or nm/s (VELOCITY) */
    int32_t target_steps;     /* POSITION: the target in steps; VELOCITY: the commanded rate, millisteps/s */
    int32_t steps;            /* steps issued (what the firmware reports) */
    int32_t frac_usteps;      /* step fraction carried between ticks, 1e-6 step */
    int32_t rate_mhz;         /* step rate of the last tick, millisteps/s */
    /* step-domain copies of the configuration, recomputed only when the parameters change (no 64-bit
       division in the per-tick path: an ATmega328P has about 16,000 cycles per 1 ms tick for all devices) */
    int32_t cfg_vmax, cfg_lo, cfg_hi;            /* the fixed-point values they were made from */
    int32_t cap_mhz, lo_steps, hi_steps, lo_fault_steps, hi_fault_steps;
    int32_t wire_per_step_q16;                   /* STATUS position units (1e-7 m) per step, * 2^16 */
    int32_t steps_per_wire_q24;                  /* steps per 1e-7 m, * 2^24 (commands: no 64-bit division) */
} fw_stepper_t;

typedef struct {
    uint8_t enabled, limited;
    int32_t setpoint_ua, current_ua, duty_ppm, temperature_mdegc;
} fw_sma_t;

typedef struct {
    uint8_t commanded, powered, timing;
    int32_t position_urad, target_urad;
    uint32_t move_started;
} fw_lock_t;

typedef struct {
    int32_t ring[FW_LC_RING];
    uint8_t head, count, averaging, new_sample, saturated;
    uint32_t next_sample_t;
    int32_t cfg_rate;                /* sample_rate (mHz) the period was computed from */
    uint32_t period_us;
} fw_loadcell_t;

typedef struct {
    uint8_t streaming;
} fw_tracker_t;

struct fw_class_ops;

typedef struct {
    const FW_ROM fw_device_desc_t *desc;
    const FW_ROM fw_class_t *cls;
    const FW_ROM struct fw_class_ops *ops;   /* the class behaviour (resolved once at power-on) */
    uint8_t index;
    uint8_t state, fault_code, hb_counter, malformed_emcy_sent;
    uint16_t rx_errors, boots;
    uint32_t boot_t, last_host_t, next_hb_t, next_status_t, last_malformed_emcy_t;
    uint32_t cfg[FW_MAX_PARAMS];     /* configuration in force, float32 bits (what READ answers) */
    int32_t fx[FW_MAX_PARAMS];       /* the same in fixed point (table fx_mult; 0: not used) */
    union {
        fw_stepper_t stepper;
        fw_sma_t sma;
        fw_lock_t lock;
        fw_loadcell_t loadcell;
        fw_tracker_t tracker;
    } u;
} fw_device_t;

/* -- the board ------------------------------------------------------------------------------------ */
typedef struct {
    uint8_t n;
    fw_device_t dev[FW_MAX_DEVICES];
} fw_board_t;

extern fw_board_t fw_board;

/* power-on: every device boots (state BOOT, boot-up heartbeat) */
void fw_board_init(const FW_ROM fw_device_desc_t *descs, uint8_t n, uint32_t now);
/* one received frame (decoded, routed, or counted as malformed by the device it addresses) */
void fw_board_receive(const fw_frame_t *f, uint32_t now);
/* advance every device to now: physics, watchdog, periodic frames (call every 1 ms or faster) */
void fw_board_tick(uint32_t now);

/* -- shared by the class files -------------------------------------------------------------------- */
int32_t fw_param(const fw_device_t *d, uint8_t index);        /* fixed-point value in force */
uint8_t fw_pid(const fw_device_t *d, uint8_t index);          /* parameter id */
void fw_raise_fault(fw_device_t *d, uint32_t t, uint8_t code, uint16_t detail, uint32_t value_bits);
void fw_emcy(fw_device_t *d, uint8_t code, uint16_t detail, uint32_t value_bits);
void fw_send(const fw_device_t *d, uint8_t function, const uint8_t *data, uint8_t dlc);
void fw_set_param_bits(fw_device_t *d, uint8_t index, uint32_t bits);
int32_t fw_clip(int32_t v, int32_t lo, int32_t hi);
int fw_above(int32_t value, int32_t limit);                   /* value > limit beyond float32 rounding */
int fw_below(int32_t value, int32_t limit);

#endif
