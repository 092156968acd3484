/* Cortex-M4 HAL for an STM32F401 (Nucleo-F401RE) on its 16 MHz internal clock: slcan over USART2
   (PA2/PA3, the ST-LINK virtual COM port) at 1 Mbit/s, a 1 kHz SysTick, four stepper axes
   (STEP PA8 PA9 PA10 PB3, DIR PB4 PB5 PB10 PA6, shared ENABLE PA7 active low), four HX711 (DOUT PC0..PC3,
   shared SCK PC4), two servos and two SMA PWM outputs as software PWM on PB6 PB7 / PB8 PB9 (tick rate).
   Registers by address (RM0368), no vendor library. */
#include <stdint.h>
#include <string.h>

#include "fw_board_table.h"
#include "fw_device.h"
#include "fw_hal.h"
#include "fw_slcan.h"

#define REG(addr) (*(volatile uint32_t *)(addr))
#define RCC_AHB1ENR REG(0x40023830u)
#define RCC_APB1ENR REG(0x40023840u)
#define GPIO_BASE(port) (0x40020000u + 0x400u * (port))   /* A=0, B=1, C=2 */
#define GPIO_MODER(p) REG(GPIO_BASE(p) + 0x00u)
#define GPIO_IDR(p) REG(GPIO_BASE(p) + 0x10u)
#define GPIO_BSRR(p) REG(GPIO_BASE(p) + 0x18u)
#define GPIO_AFRL(p) REG(GPIO_BASE(p) + 0x20u)
#define USART2_SR REG(0x40004400u)
#define USART2_DR REG(0x40004404u)
#define USART2_BRR REG(0x40004408u)
#define USART2_CR1 REG(0x4000440Cu)
#define SYST_CSR REG(0xE000E010u)
#define SYST_RVR REG(0xE000E014u)
#define SYST_CVR REG(0xE000E018u)
#define NVIC_ISER1 REG(0xE000E104u)
#define CORE_HZ 16000000u
#define SMA_SUPPLY_MV 12000l     /* assumed driver supply (the simulator's default) */
#define SMA_COIL_MOHM 1000l      /* paper 000: 1 Ohm */
#define AMBIENT_MDEGC 20000l

enum { PA = 0, PB = 1, PC = 2 };
typedef struct { uint8_t port, pin; } pin_t;

static const pin_t step_pin[4] = {{PA, 8}, {PA, 9}, {PA, 10}, {PB, 3}};
static const pin_t dir_pin[4] = {{PB, 4}, {PB, 5}, {PB, 10}, {PA, 6}};
static const pin_t pwm_pin[4] = {{PB, 6}, {PB, 7}, {PB, 8}, {PB, 9}};   /* servo 0, 1, SMA 0, 1 */

static volatile uint32_t ms;
static volatile uint8_t rx_buf[256];
static volatile uint8_t rx_head, rx_tail;
static char tx_buf[1024];
static volatile uint16_t tx_head, tx_tail;
static fw_slcan_t line;
static uint8_t axis_of[FW_MAX_DEVICES], cell_of[FW_MAX_DEVICES], pwm_of[FW_MAX_DEVICES];
static int32_t hx_value[4];
static uint16_t pwm_duty_permille[4];        /* software PWM duty, per 1000 (servo: 20 ms frame) */
static int32_t sma_setpoint_ua[2];

static void pin_set(pin_t p, int on)
{
    GPIO_BSRR(p.port) = on ? (1u << p.pin) : (1u << (p.pin + 16u));
}

static void pin_output(pin_t p)
{
    GPIO_MODER(p.port) = (GPIO_MODER(p.port) & ~(3u << (2u * p.pin))) | (1u << (2u * p.pin));
}

void systick_handler(void)
{
    ms++;
}

void usart2_handler(void)
{
    if (USART2_SR & (1u << 5)) {                     /* RXNE */
        uint8_t c = (uint8_t)USART2_DR;
        uint8_t next = (uint8_t)(rx_head + 1u);
        if (next != rx_tail) {
            rx_buf[rx_head] = c;
            rx_head = next;
        }
    }
    if ((USART2_CR1 & (1u << 7)) && (USART2_SR & (1u << 7))) {   /* TXE with its interrupt on */
        if (tx_head == tx_tail) {
            USART2_CR1 &= ~(1u << 7);
        } else {
            USART2_DR = (uint8_t)tx_buf[tx_tail];
            tx_tail = (uint16_t)((tx_tail + 1u) % sizeof tx_buf);
        }
    }
}

uint32_t fw_hal_now_us(void)
{
    uint32_t m1, m2, cv;
    do {
        m1 = ms;
        cv = SYST_CVR;
        m2 = ms;
    } while (m1 != m2);
    return m1 * 1000u + (CORE_HZ / 1000u - 1u - cv) / (CORE_HZ / 1000000u);
}

void fw_slcan_port_write(const char *buf, uint8_t n)
{
    uint8_t i;
    for (i = 0; i < n; i++) {
        uint16_t next = (uint16_t)((tx_head + 1u) % sizeof tx_buf);
        if (next == tx_tail) {
            return;                                  /* overrun: drop */
        }
        tx_buf[tx_head] = buf[i];
        tx_head = next;
    }
    USART2_CR1 |= 1u << 7;
}

int fw_hal_send(const fw_frame_t *frame)
{
    return fw_slcan_send(&line, frame);
}

void fw_hal_stepper_enable(uint8_t dev, uint8_t on)
{
    static uint8_t mask;
    pin_t en = {PA, 7};
    mask = on ? (uint8_t)(mask | (1u << axis_of[dev])) : (uint8_t)(mask & ~(1u << axis_of[dev]));
    pin_set(en, mask == 0u);
}

void fw_hal_stepper_step(uint8_t dev, int32_t n)
{
    uint8_t a = axis_of[dev];
    volatile int i;
    pin_set(dir_pin[a], n >= 0);
    if (n < 0) {
        n = -n;
    }
    while (n-- > 0) {
        pin_set(step_pin[a], 1);
        for (i = 0; i < 8; i++) {
        }
        pin_set(step_pin[a], 0);
        for (i = 0; i < 8; i++) {
        }
    }
}

static void hx711_read_all(void)
{
    uint32_t v[4] = {0, 0, 0, 0};
    uint8_t bit, k;
    pin_t sck = {PC, 4};
    volatile int i;
    if (GPIO_IDR(PC) & 0x0Fu) {
        return;                                      /* not ready: keep the last conversion */
    }
    for (bit = 0; bit < 25u; bit++) {
        uint32_t pins;
        pin_set(sck, 1);
        for (i = 0; i < 4; i++) {
        }
        pins = GPIO_IDR(PC);
        pin_set(sck, 0);
        for (i = 0; i < 4; i++) {
        }
        if (bit < 24u) {
            for (k = 0; k < 4u; k++) {
                v[k] = (v[k] << 1) | ((pins >> k) & 1u);
            }
        }
    }
    for (k = 0; k < 4u; k++) {
        hx_value[k] = (v[k] & 0x800000u) ? (int32_t)(v[k] | 0xFF000000u) : (int32_t)v[k];
    }
}

int fw_hal_adc_read(uint8_t dev, int32_t *counts)
{
    if (cell_of[dev] == 0u) {
        hx711_read_all();
    }
    *counts = hx_value[cell_of[dev] & 3u];
    return 1;
}

void fw_hal_servo(uint8_t dev, int32_t target_urad, uint8_t powered)
{
    /* 1.5 ms +- 0.5 ms per 1.5708 rad, as a share of the 20 ms frame (software PWM at the 1 ms tick:
       a real board puts this on a timer channel) */
    int32_t pulse_us = 1500l + (int32_t)((int64_t)target_urad * 500 / 1570796);
    pwm_duty_permille[pwm_of[dev] & 1u] = powered ? (uint16_t)(fw_clip(pulse_us, 500, 2500) / 20) : 0u;
}

void fw_hal_sma_output(uint8_t dev, int32_t setpoint_ua, int32_t max_duty_ppm)
{
    int32_t duty_ppm = (int32_t)((int64_t)setpoint_ua * SMA_COIL_MOHM / SMA_SUPPLY_MV);
    if (duty_ppm > max_duty_ppm) {
        duty_ppm = max_duty_ppm;
    }
    sma_setpoint_ua[pwm_of[dev] & 1u] = setpoint_ua;
    pwm_duty_permille[2u + (pwm_of[dev] & 1u)] = (uint16_t)(duty_ppm / 1000);
}

void fw_hal_sma_measure(uint8_t dev, fw_sma_meas_t *m)
{
    uint8_t k = pwm_of[dev] & 1u;
    m->duty_ppm = (int32_t)pwm_duty_permille[2u + k] * 1000;
    m->current_ua = (int32_t)((int64_t)m->duty_ppm * SMA_SUPPLY_MV / SMA_COIL_MOHM);
    m->limited = m->current_ua + 1000l < sma_setpoint_ua[k];
    m->temperature_mdegc = AMBIENT_MDEGC;
}

int fw_hal_tracker_marker(uint8_t dev, uint8_t k, int32_t xyz_um[3])
{
    (void)dev; (void)k;
    xyz_um[0] = xyz_um[1] = xyz_um[2] = 0;
    return 0;
}

static void software_pwm(uint32_t now_ms)
{
    uint8_t k;
    for (k = 0; k < 4u; k++) {
        uint32_t period = k < 2u ? 20u : 10u;       /* servo 20 ms frame, SMA 10 ms */
        pin_set(pwm_pin[k], (now_ms % period) * 1000u < (uint32_t)pwm_duty_permille[k] * period);
    }
}

static void hardware_init(void)
{
    uint8_t i, axes = 0, cells = 0, servos = 0, smas = 0;
    for (i = 0; i < fw_board_n; i++) {
        switch (fw_board_descs[i].class_id) {
        case FW_CLASS_MOTOR: axis_of[i] = (uint8_t)(axes++ & 3u); break;
        case FW_CLASS_LOADCELL: cell_of[i] = (uint8_t)(cells++ & 3u); break;
        case FW_CLASS_LOCK: pwm_of[i] = (uint8_t)(servos++ & 1u); break;
        case FW_CLASS_SMA: pwm_of[i] = (uint8_t)(smas++ & 1u); break;
        default: break;
        }
    }
    RCC_AHB1ENR |= 0x7u;                             /* GPIOA..C */
    RCC_APB1ENR |= 1u << 17;                         /* USART2 */
    for (i = 0; i < 4u; i++) {
        pin_output(step_pin[i]);
        pin_output(dir_pin[i]);
        pin_output(pwm_pin[i]);
    }
    {
        pin_t en = {PA, 7}, sck = {PC, 4};
        pin_output(en);
        pin_set(en, 1);
        pin_output(sck);
    }
    /* PA2/PA3 alternate function 7 (USART2) */
    GPIO_MODER(PA) = (GPIO_MODER(PA) & ~(0xFu << 4)) | (0xAu << 4);
    GPIO_AFRL(PA) = (GPIO_AFRL(PA) & ~(0xFFu << 8)) | (0x77u << 8);
    USART2_BRR = CORE_HZ / 1000000u;                 /* 1 Mbit/s */
    USART2_CR1 = (1u << 13) | (1u << 5) | (1u << 3) | (1u << 2);   /* UE, RXNEIE, TE, RE */
    NVIC_ISER1 = 1u << (38 - 32);                    /* USART2 IRQ 38 */
    SYST_RVR = CORE_HZ / 1000u - 1u;
    SYST_CVR = 0u;
    SYST_CSR = 0x7u;                                 /* core clock, interrupt, enable */
}

int main(void)
{
    uint32_t next;
    hardware_init();
    fw_board_init(fw_board_descs, fw_board_n, fw_hal_now_us());
    next = fw_hal_now_us();
    for (;;) {
        while (rx_tail != rx_head) {
            uint8_t c = rx_buf[rx_tail];
            rx_tail = (uint8_t)(rx_tail + 1u);
            fw_slcan_rx(&line, c, fw_hal_now_us());
        }
        if ((int32_t)(fw_hal_now_us() - next) >= 0) {
            fw_board_tick(next);
            software_pwm(next / 1000u);
            next += 1000u;
        }
    }
}

/* -- start-up: vector table, .data/.bss set-up ------------------------------------------------------------ */
extern uint32_t _sdata, _edata, _etext, _sbss, _ebss, _stack_top;

void reset_handler(void)
{
    uint32_t *src = &_etext, *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; dst++) {
        *dst = 0u;
    }
    (void)main();
    for (;;) {
    }
}

static void default_handler(void)
{
    for (;;) {
    }
}

typedef void (*vector_t)(void);
__attribute__((section(".isr_vector"), used)) static const vector_t vectors[16 + 39] = {
    (vector_t)(uintptr_t)&_stack_top, reset_handler, default_handler, default_handler, default_handler,
    default_handler, default_handler, 0, 0, 0, 0, default_handler, default_handler, 0, default_handler,
    systick_handler,
    [16 + 38] = usart2_handler,
};
