/* Plant stubs for the host build, so that a host sees physical responses from the board process:
   a stepper axis whose carriage follows the steps as a first-order lag and loses steps above its stall
   force, a load cell on a spring (the tendon) pulled by its paired axis, a lumped SMA thermal model
   behind a first-order current loop, and a static tracker marker.  Double precision: this is the PC. */
#ifndef PLANT_H
#define PLANT_H

#include <stdint.h>

#define PLANT_KEYS 12

typedef struct {
    double k[PLANT_KEYS];
} plant_params_t;

/* keys, per device class */
enum {
    P_AXIS_TAU_S = 0, P_AXIS_STEP_M, P_AXIS_STALL_N,
    P_LC_TRUE_SCALE = 0, P_LC_ZERO_OFFSET, P_LC_NOISE, P_LC_DRIFT, P_LC_SPRING_N_M, P_LC_SLACK_M, P_LC_AXIS,
    P_SMA_R = 0, P_SMA_HEAT_CAP, P_SMA_CONDUCTANCE, P_SMA_AMBIENT_C, P_SMA_INITIAL_C, P_SMA_SUPPLY_V, P_SMA_TAU_I,
    P_TR_X = 0, P_TR_Y, P_TR_Z
};

void plant_init(uint8_t n, const uint8_t *class_ids, const plant_params_t *params, uint32_t seed);
void plant_step(double dt_s, double t_s);
double plant_carriage_m(uint8_t dev);
double plant_sma_current_a(uint8_t dev);

#endif
