/* The one interface between the portable core and a board: time, frames out, and each device's I/O.
   A port implements every function below (see docs/firmware.md, "Porting the HAL").  ``dev`` is the
   device's position on the board (0 .. n-1, the order of the board description).  Units are the
   firmware's fixed-point units: us, nm, uA, mdegC, urad, ADC counts, um. */
#ifndef FW_HAL_H
#define FW_HAL_H

#include <stdint.h>
#include "fw_frame.h"

/* monotonic time in microseconds (wraps after 71 min; the core only uses differences) */
uint32_t fw_hal_now_us(void);

/* queue one frame for the bus or serial line; return 0 when taken, nonzero when dropped */
int fw_hal_send(const fw_frame_t *frame);

/* stepper axis: enable the driver (coils energised) or not; issue |n| steps in the sign's direction */
void fw_hal_stepper_enable(uint8_t dev, uint8_t on);
void fw_hal_stepper_step(uint8_t dev, int32_t n);

/* SMA current driver: regulate to setpoint_ua (0 = output stage off), duty capped at max_duty_ppm */
void fw_hal_sma_output(uint8_t dev, int32_t setpoint_ua, int32_t max_duty_ppm);
typedef struct {
    int32_t current_ua;      /* measured current (PWM average) */
    int32_t duty_ppm;        /* PWM duty */
    int32_t temperature_mdegc; /* spring temperature (sensor or estimate) */
    uint8_t limited;         /* the duty cap limits the current */
} fw_sma_meas_t;
void fw_hal_sma_measure(uint8_t dev, fw_sma_meas_t *m);

/* lock servo: drive the horn towards target_urad when powered, else leave it unpowered in place */
void fw_hal_servo(uint8_t dev, int32_t target_urad, uint8_t powered);

/* load-cell ADC: one conversion in counts (24-bit signed); return 0 when the reading is invalid */
int fw_hal_adc_read(uint8_t dev, int32_t *counts);

/* tracker: marker k position in um; return 0 when the marker is not seen */
int fw_hal_tracker_marker(uint8_t dev, uint8_t k, int32_t xyz_um[3]);

#endif
