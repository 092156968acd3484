/* Plant stubs of the host build (see plant.h), and the device half of the HAL that reads them. */
#include <math.h>
#include <string.h>

#include "fw_device.h"
#include "fw_hal.h"
#include "plant.h"

typedef struct {
    uint8_t class_id;
    plant_params_t p;
    /* stepper axis */
    double cmd_m, x_m;
    uint8_t enabled;
    /* sma */
    double setpoint_a, current_a, temp_c, max_duty;
    /* lock */
    int32_t servo_target;
    uint8_t servo_powered;
} plant_dev_t;

static plant_dev_t pd[FW_MAX_DEVICES];
static uint8_t n_dev;
static double now_s;
static uint64_t rng_state;

static double uniform(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return ((double)(rng_state >> 11) + 0.5) / 9007199254740992.0;
}

static double gaussian(void)
{
    return sqrt(-2.0 * log(uniform())) * cos(6.283185307179586 * uniform());
}

void plant_init(uint8_t n, const uint8_t *class_ids, const plant_params_t *params, uint32_t seed)
{
    uint8_t i;
    memset(pd, 0, sizeof pd);
    n_dev = n;
    rng_state = 0x9E3779B97F4A7C15ull ^ seed;
    for (i = 0; i < n; i++) {
        pd[i].class_id = class_ids[i];
        pd[i].p = params[i];
        if (class_ids[i] == FW_CLASS_SMA) {
            pd[i].temp_c = params[i].k[P_SMA_INITIAL_C];
        }
    }
}

/* tension of the spring a load cell sits on, N (tension only: a slack tendon carries nothing) */
static double spring_force_n(const plant_dev_t *lc)
{
    int axis = (int)lc->p.k[P_LC_AXIS];
    double stretch;
    if (axis < 0 || axis >= n_dev) {
        return 0.0;
    }
    stretch = pd[axis].x_m - lc->p.k[P_LC_SLACK_M];
    return stretch > 0.0 ? lc->p.k[P_LC_SPRING_N_M] * stretch : 0.0;
}

/* the load a stepper axis pulls against: the springs of the load cells paired with it */
static double axis_load_n(uint8_t axis)
{
    uint8_t i;
    double f = 0.0;
    for (i = 0; i < n_dev; i++) {
        if (pd[i].class_id == FW_CLASS_LOADCELL && (int)pd[i].p.k[P_LC_AXIS] == axis) {
            f += spring_force_n(&pd[i]);
        }
    }
    return f;
}

void plant_step(double dt_s, double t_s)
{
    uint8_t i;
    now_s = t_s;
    for (i = 0; i < n_dev; i++) {
        plant_dev_t *d = &pd[i];
        if (d->class_id == FW_CLASS_MOTOR) {
            double tau = d->p.k[P_AXIS_TAU_S];
            d->x_m = d->cmd_m + (d->x_m - d->cmd_m) * (tau > 0 ? exp(-dt_s / tau) : 0.0);
        } else if (d->class_id == FW_CLASS_SMA) {
            double r = d->p.k[P_SMA_R], cap = d->max_duty * d->p.k[P_SMA_SUPPLY_V] / r;
            double target = d->setpoint_a < cap ? d->setpoint_a : cap;
            double tau_th = d->p.k[P_SMA_HEAT_CAP] / d->p.k[P_SMA_CONDUCTANCE], steady;
            if (target == 0.0 && d->current_a < 1e-6) {
                d->current_a = 0.0;
            } else {
                d->current_a = target + (d->current_a - target) * exp(-dt_s / d->p.k[P_SMA_TAU_I]);
            }
            steady = d->current_a * d->current_a * r / d->p.k[P_SMA_CONDUCTANCE] + d->p.k[P_SMA_AMBIENT_C];
            d->temp_c = steady + (d->temp_c - steady) * exp(-dt_s / tau_th);
        }
    }
}

double plant_carriage_m(uint8_t dev)
{
    return pd[dev].x_m;
}

double plant_sma_current_a(uint8_t dev)
{
    return pd[dev].current_a;
}

/* -- the device half of the HAL -------------------------------------------------------------------- */
void fw_hal_stepper_enable(uint8_t dev, uint8_t on)
{
    pd[dev].enabled = on;
}

void fw_hal_stepper_step(uint8_t dev, int32_t n)
{
    plant_dev_t *d = &pd[dev];
    if (!d->enabled) {
        return;
    }
    if (n > 0 && axis_load_n(dev) > d->p.k[P_AXIS_STALL_N]) {
        return;                                   /* stalled: the steps are lost (open loop) */
    }
    d->cmd_m += (double)n * d->p.k[P_AXIS_STEP_M];
}

void fw_hal_sma_output(uint8_t dev, int32_t setpoint_ua, int32_t max_duty_ppm)
{
    pd[dev].setpoint_a = setpoint_ua * 1e-6;
    pd[dev].max_duty = max_duty_ppm * 1e-6;
    if (setpoint_ua == 0) {
        pd[dev].setpoint_a = 0.0;                 /* output stage off */
    }
}

void fw_hal_sma_measure(uint8_t dev, fw_sma_meas_t *m)
{
    plant_dev_t *d = &pd[dev];
    double r = d->p.k[P_SMA_R], v = d->p.k[P_SMA_SUPPLY_V];
    double duty = v > 0 ? d->current_a * r / v : 0.0;
    m->current_ua = (int32_t)lround(d->current_a * 1e6);
    m->duty_ppm = (int32_t)lround((duty > 1.0 ? 1.0 : duty) * 1e6);
    m->temperature_mdegc = (int32_t)lround(d->temp_c * 1e3);
    m->limited = d->setpoint_a > d->max_duty * v / r + 1e-12;
}

void fw_hal_servo(uint8_t dev, int32_t target_urad, uint8_t powered)
{
    pd[dev].servo_target = target_urad;
    pd[dev].servo_powered = powered;
}

int fw_hal_adc_read(uint8_t dev, int32_t *counts)
{
    plant_dev_t *d = &pd[dev];
    double raw = d->p.k[P_LC_ZERO_OFFSET] + spring_force_n(d) / d->p.k[P_LC_TRUE_SCALE]
                 + d->p.k[P_LC_DRIFT] * now_s + d->p.k[P_LC_NOISE] * gaussian();
    if (raw > 8388607.0) {
        raw = 8388607.0;
    } else if (raw < -8388608.0) {
        raw = -8388608.0;
    }
    *counts = (int32_t)lround(raw);
    return 1;
}

int fw_hal_tracker_marker(uint8_t dev, uint8_t k, int32_t xyz_um[3])
{
    plant_dev_t *d = &pd[dev];
    (void)k;
    xyz_um[0] = (int32_t)lround(d->p.k[P_TR_X] * 1e6);
    xyz_um[1] = (int32_t)lround(d->p.k[P_TR_Y] * 1e6);
    xyz_um[2] = (int32_t)lround(d->p.k[P_TR_Z] * 1e6);
    return 1;
}
