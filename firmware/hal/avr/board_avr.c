/* ATmega328P (Arduino Uno) HAL: slcan over the UART (FW_UART_BAUD, the Uno's USB-serial bridge), a 1 kHz
   tick on Timer0, up to four stepper axes on a CNC-shield pin map, up to four HX711 load-cell amplifiers
   read together on one shared clock, two hobby servos on Timer1 and two SMA PWM outputs on Timer2.

   Pin map (Arduino names; change here for another wiring):
     stepper STEP  D2 D3 D4 D12     DIR  D5 D6 D7 D13     shared ENABLE D8 (active low)
     HX711   DOUT  A0 A1 A2 A3      shared SCK A4
     servo   D9 (OC1A) D10 (OC1B)   SMA PWM D11 (OC2A) D3 (OC2B; not with a 2nd stepper)
     SMA current sense: ADC7 ... not on the Uno; this HAL reports the commanded current (open loop, see
     docs/firmware.md) and the ambient temperature unless FW_AVR_SMA_THERMISTOR is wired. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>

#include "fw_board_table.h"
#include "fw_device.h"
#include "fw_hal.h"
#include "fw_slcan.h"

#ifndef FW_UART_BAUD
#define FW_UART_BAUD 1000000ul   /* 1 Mbit/s: exact at 16 MHz with U2X; the host must open the tty at this rate */
#endif
#define BAUD_DIVISOR ((F_CPU + 4ul * FW_UART_BAUD) / (8ul * FW_UART_BAUD) - 1ul)   /* U2X, rounded */
#define RX_BYTES 48u
#define TX_BYTES 64u             /* a full buffer waits for the UART (10 us a byte) instead of dropping */
#define SMA_SUPPLY_MV 12000l     /* assumed driver supply, mV (the simulator's default) */
#define SMA_COIL_MOHM 1000l      /* coil resistance, mOhm (paper 000: 1 Ohm) */
#define AMBIENT_MDEGC 20000l

static volatile uint8_t rx_buf[RX_BYTES], tx_buf[TX_BYTES];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;
static volatile uint32_t ms;
static fw_slcan_t line;

ISR(USART_RX_vect)
{
    uint8_t next = (uint8_t)((rx_head + 1u) % RX_BYTES);
    uint8_t c = UDR0;
    if (next != rx_tail) {
        rx_buf[rx_head] = c;
        rx_head = next;
    }
}

ISR(USART_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1u) % TX_BYTES);
}

ISR(TIMER0_COMPA_vect)
{
    ms++;
}

uint32_t fw_hal_now_us(void)
{
    uint32_t m;
    uint8_t t, flag;
    cli();
    m = ms;
    t = TCNT0;
    flag = TIFR0 & _BV(OCF0A);
    sei();
    if (flag && t < 125u) {
        m++;                                    /* the compare fired but its interrupt has not run yet */
    }
    return m * 1000ul + (uint32_t)t * 4ul;      /* 64 prescaler: 4 us per count */
}

void fw_slcan_port_write(const char *buf, uint8_t n)
{
    uint8_t i;
    for (i = 0; i < n; i++) {
        uint8_t next = (uint8_t)((tx_head + 1u) % TX_BYTES);
        while (next == tx_tail) {
            UCSR0B |= _BV(UDRIE0);              /* a status burst (~250 B every 10 ms): wait for the UART */
        }
        tx_buf[tx_head] = (uint8_t)buf[i];
        tx_head = next;
    }
    UCSR0B |= _BV(UDRIE0);
}

int fw_hal_send(const fw_frame_t *frame)
{
    return fw_slcan_send(&line, frame);
}

/* -- steppers ---------------------------------------------------------------------------------------- */
static const FW_ROM uint8_t step_bit[4] = {_BV(PD2), _BV(PD3), _BV(PD4), _BV(PB4)};
static const FW_ROM uint8_t dir_bit[4] = {_BV(PD5), _BV(PD6), _BV(PD7), _BV(PB5)};
static uint8_t axis_of[FW_MAX_DEVICES], enabled_mask;

void fw_hal_stepper_enable(uint8_t dev, uint8_t on)
{
    uint8_t bit = (uint8_t)(1u << axis_of[dev]);
    enabled_mask = on ? (uint8_t)(enabled_mask | bit) : (uint8_t)(enabled_mask & ~bit);
    if (enabled_mask) {
        PORTB &= (uint8_t)~_BV(PB0);
    } else {
        PORTB |= _BV(PB0);
    }
}

void fw_hal_stepper_step(uint8_t dev, int32_t n)
{
    uint8_t a = axis_of[dev];
    volatile uint8_t *port = a < 3u ? &PORTD : &PORTB;
    uint8_t s = step_bit[a], d = dir_bit[a];
    if (n < 0) {
        *port &= (uint8_t)~d;
        n = -n;
    } else {
        *port |= d;
    }
    while (n-- > 0) {                           /* >= 1 us high, as A4988/DRV8825 drivers need */
        *port |= s;
        __asm__ __volatile__("nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop");
        *port &= (uint8_t)~s;
        __asm__ __volatile__("nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop\n nop");
    }
}

/* -- HX711 x4 on one clock ------------------------------------------------------------------------------ */
static int32_t hx_value[4];
static uint8_t cell_of[FW_MAX_DEVICES];

static void hx711_read_all(void)
{
    uint32_t v[4] = {0, 0, 0, 0};
    uint8_t bit, k;
    if (PINC & 0x0Fu) {
        return;                                 /* a DOUT is still high: conversion not ready, keep the last */
    }
    cli();
    for (bit = 0; bit < 24u; bit++) {
        uint8_t pins;
        PORTC |= _BV(PC4);
        __asm__ __volatile__("nop\n nop\n nop\n nop");
        pins = PINC;
        PORTC &= (uint8_t)~_BV(PC4);
        for (k = 0; k < 4u; k++) {
            v[k] = (v[k] << 1) | ((pins >> k) & 1u);
        }
    }
    PORTC |= _BV(PC4);                          /* 25th pulse: channel A, gain 128 next */
    __asm__ __volatile__("nop\n nop\n nop\n nop");
    PORTC &= (uint8_t)~_BV(PC4);
    sei();
    for (k = 0; k < 4u; k++) {
        hx_value[k] = (v[k] & 0x800000ul) ? (int32_t)(v[k] | 0xFF000000ul) : (int32_t)v[k];
    }
}

int fw_hal_adc_read(uint8_t dev, int32_t *counts)
{
    if (cell_of[dev] == 0u) {
        hx711_read_all();                       /* the first cell's sample slot reads all four */
    }
    *counts = hx_value[cell_of[dev]];
    return 1;
}

/* -- servos on Timer1 (50 Hz, 0.5 us resolution), SMA PWM on Timer2 --------------------------------------- */
static uint8_t servo_of[FW_MAX_DEVICES], sma_of[FW_MAX_DEVICES];
static int32_t sma_setpoint_ua[2];

void fw_hal_servo(uint8_t dev, int32_t target_urad, uint8_t powered)
{
    /* 1.5 ms at 0 rad, +-0.5 ms per 1.5708 rad (a 180-degree hobby servo) */
    int32_t pulse_halfus = 3000l + (int32_t)((int64_t)target_urad * 1000 / 1570796);
    uint16_t ocr = powered ? (uint16_t)fw_clip(pulse_halfus, 1000, 5000) : 0u;
    if (servo_of[dev] == 0u) {
        OCR1A = ocr;
    } else {
        OCR1B = ocr;
    }
}

void fw_hal_sma_output(uint8_t dev, int32_t setpoint_ua, int32_t max_duty_ppm)
{
    /* open loop: duty = I R / V, capped at max_duty */
    int32_t duty_ppm = (int32_t)((int64_t)setpoint_ua * SMA_COIL_MOHM / SMA_SUPPLY_MV);
    uint8_t ocr;
    if (duty_ppm > max_duty_ppm) {
        duty_ppm = max_duty_ppm;
    }
    ocr = (uint8_t)((int64_t)duty_ppm * 255 / 1000000);
    sma_setpoint_ua[sma_of[dev]] = setpoint_ua;
    if (sma_of[dev] == 0u) {
        OCR2A = ocr;
    } else {
        OCR2B = ocr;
    }
}

void fw_hal_sma_measure(uint8_t dev, fw_sma_meas_t *m)
{
    uint8_t ocr = sma_of[dev] == 0u ? OCR2A : OCR2B;
    m->duty_ppm = (int32_t)ocr * 1000000l / 255;
    m->current_ua = (int32_t)((int64_t)m->duty_ppm * SMA_SUPPLY_MV / SMA_COIL_MOHM);
    m->limited = m->current_ua + 1000l < sma_setpoint_ua[sma_of[dev]];
    m->temperature_mdegc = AMBIENT_MDEGC;
}

int fw_hal_tracker_marker(uint8_t dev, uint8_t k, int32_t xyz_um[3])
{
    (void)dev; (void)k;
    xyz_um[0] = xyz_um[1] = xyz_um[2] = 0;
    return 0;                                   /* no tracker on an MCU board */
}

static void hardware_init(void)
{
    uint8_t i, axes = 0, cells = 0, servos = 0, smas = 0;
    for (i = 0; i < fw_board_n; i++) {
        switch (fw_board_descs[i].class_id) {
        case FW_CLASS_MOTOR: axis_of[i] = (uint8_t)(axes++ & 3u); break;
        case FW_CLASS_LOADCELL: cell_of[i] = (uint8_t)(cells++ & 3u); break;
        case FW_CLASS_LOCK: servo_of[i] = (uint8_t)(servos++ & 1u); break;
        case FW_CLASS_SMA: sma_of[i] = (uint8_t)(smas++ & 1u); break;
        default: break;
        }
    }
    DDRD |= _BV(PD2) | _BV(PD3) | _BV(PD4) | _BV(PD5) | _BV(PD6) | _BV(PD7);
    DDRB |= _BV(PB0) | _BV(PB1) | _BV(PB2) | _BV(PB3) | _BV(PB4) | _BV(PB5);
    PORTB |= _BV(PB0);                          /* steppers disabled */
    DDRC = _BV(PC4);                            /* HX711 clock out, DOUTs in */
    /* UART 1 Mbit/s 8N1 */
    UCSR0A = _BV(U2X0);
    UBRR0 = BAUD_DIVISOR;
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    /* Timer0: 1 kHz compare (16 MHz / 64 / 250) */
    TCCR0A = _BV(WGM01);
    TCCR0B = _BV(CS01) | _BV(CS00);
    OCR0A = 249u;
    TIMSK0 = _BV(OCIE0A);
    /* Timer1: fast PWM, TOP = ICR1 = 40000 half-us (20 ms), servos unpowered (0) */
    TCCR1A = _BV(COM1A1) | _BV(COM1B1) | _BV(WGM11);
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS11);
    ICR1 = 39999u;
    OCR1A = 0u;
    OCR1B = 0u;
    /* Timer2: fast PWM 7.8 kHz for the SMA drivers, off */
    TCCR2A = _BV(COM2A1) | _BV(COM2B1) | _BV(WGM21) | _BV(WGM20);
    TCCR2B = _BV(CS21);
    OCR2A = 0u;
    OCR2B = 0u;
}

int main(void)
{
    uint32_t next;
    hardware_init();
    sei();
    fw_board_init(fw_board_descs, fw_board_n, fw_hal_now_us());
    next = fw_hal_now_us();
    for (;;) {
        while (rx_tail != rx_head) {
            uint8_t c = rx_buf[rx_tail];
            rx_tail = (uint8_t)((rx_tail + 1u) % RX_BYTES);
            fw_slcan_rx(&line, c, fw_hal_now_us());
        }
        if ((int32_t)(fw_hal_now_us() - next) >= 0) {
            fw_board_tick(next);
            next += 1000u;
        }
    }
}
