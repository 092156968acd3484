/* CPU time of the core on an ATmega328P, measured in a simulator (simavr) with Timer1 counting cycles:
   a board (the compiled-in table) is started, the host's traffic of a run is fed in as slcan lines
   (NMT START, 50 Hz heartbeat, one position COMMAND per axis at 100 Hz towards a far target, so every axis
   steps at its rate cap), and every 1 ms tick and every received line is timed for BENCH_TICKS ticks.
   Device I/O is stubbed (no pins): a STEP pulse on the real HAL adds about 40 cycles per step.  Results go
   out on the UART: "ticks N median M p99 P max X line_mean L hb_line H ms_max W load_permille B steps S frames F". */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>

#include "bench_wire.h"
#include "fw_board_table.h"
#include "fw_class.h"
#include "fw_f32.h"
#include "fw_device.h"
#include "fw_hal.h"
#include "fw_slcan.h"

#ifndef BENCH_TICKS
#define BENCH_TICKS 3000u
#endif
#define BUCKET 512u
#define BUCKETS 32u

static uint32_t now_us;
static fw_slcan_t line;
static uint16_t hist[BUCKETS];
static uint32_t steps_issued, frames_out, line_cycles, lines_in;
static int32_t adc_state = 15000;
static uint32_t hb_line;
static uint32_t busy_hi, busy_lo;          /* cycles in ticks and lines after START, as 2^16 + rest */
static volatile uint16_t t1_high;

ISR(TIMER1_OVF_vect)
{
    t1_high++;
}

/* CPU cycles since start: Timer1 (prescaler 1) extended to 32 bits by its overflow interrupt */
static uint32_t cycles(void)
{
    uint16_t hi, lo;
    uint8_t pending;
    cli();
    lo = TCNT1;
    pending = TIFR1 & _BV(TOV1);
    hi = t1_high;
    sei();
    if (pending && lo < 0x8000u) {
        hi++;
    }
    return ((uint32_t)hi << 16) | lo;
}

uint32_t fw_hal_now_us(void) { return now_us; }
void fw_slcan_port_write(const char *buf, uint8_t n) { (void)buf; (void)n; }
int fw_hal_send(const fw_frame_t *frame) { frames_out++; return fw_slcan_send(&line, frame); }
void fw_hal_stepper_enable(uint8_t dev, uint8_t on) { (void)dev; (void)on; }
void fw_hal_stepper_step(uint8_t dev, int32_t n) { (void)dev; steps_issued += (uint32_t)(n < 0 ? -n : n); }
void fw_hal_sma_output(uint8_t dev, int32_t sp, int32_t duty) { (void)dev; (void)sp; (void)duty; }
void fw_hal_sma_measure(uint8_t dev, fw_sma_meas_t *m) { (void)dev; m->current_ua = 0; m->duty_ppm = 0; m->temperature_mdegc = 20000; m->limited = 0; }
void fw_hal_servo(uint8_t dev, int32_t target, uint8_t powered) { (void)dev; (void)target; (void)powered; }
int fw_hal_tracker_marker(uint8_t dev, uint8_t k, int32_t xyz[3]) { (void)dev; (void)k; xyz[0] = xyz[1] = xyz[2] = 0; return 0; }
int fw_hal_adc_read(uint8_t dev, int32_t *counts)
{
    adc_state = adc_state * 1103515245l + 12345l;                /* noise-like counts */
    *counts = 15000l + ((adc_state >> 16) & 0xFF) + (int32_t)dev;
    return 1;
}

static void put(char c)
{
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = (uint8_t)c;
}

/* label from flash (PSTR): the strings would take RAM otherwise */
static void put_num(const char *label, uint32_t v)
{
    char buf[11], c;
    uint8_t n = 0;
    while ((c = (char)pgm_read_byte(label++)) != 0) {
        put(c);
    }
    do {
        buf[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v && n < sizeof buf);
    while (n) {
        put(buf[--n]);
    }
    put(' ');
}

static uint32_t feed(const char *s)
{
    uint32_t t0 = cycles(), dt;
    while (*s) {
        fw_slcan_rx(&line, (uint8_t)*s++, now_us);
    }
    dt = cycles() - t0;
    line_cycles += dt;
    lines_in++;
    return dt;
}

static uint32_t percentile(uint32_t count, uint32_t rank)
{
    uint32_t seen = 0;
    uint16_t b;
    for (b = 0; b < BUCKETS; b++) {
        seen += hist[b];
        if (seen * 1000u >= count * rank) {
            return (uint32_t)(b + 1u) * BUCKET;                  /* bucket's upper edge */
        }
    }
    return 0xFFFFFFFFul;
}

int main(void)
{
    static char cmd[] = "t09080101000000000000\r";            /* MOTORn_COMMAND, POSITION, seq, target */
    static const char hex[] = "0123456789ABCDEF";
    uint32_t k, max_tick = 0, max_ms = 0;
    uint8_t node;
    /* 0.015 m = 150000 x 1e-7 m, little endian F0 49 02 00 */
    cmd[9] = 'F'; cmd[10] = '0'; cmd[11] = '4'; cmd[12] = '9'; cmd[13] = '0'; cmd[14] = '2';
    UBRR0 = 1;
    UCSR0A = _BV(U2X0);
    UCSR0B = _BV(TXEN0);
    TCCR1A = 0;
    TCCR1B = _BV(CS10);                                          /* Timer1 = CPU cycles */
    TIMSK1 = _BV(TOIE1);
    sei();
    fw_board_init(fw_board_descs, fw_board_n, 0);
    for (k = 0; k < BENCH_TICKS; k++) {
        uint32_t t0, dt;
        uint32_t ms_cycles = 0;
        now_us = k * 1000u;
        if (k == 100u) {
            ms_cycles += feed("O\r");
            ms_cycles += feed("t00130100FF\r");                  /* NMT START, every class and node */
        }
        if (k % 20u == 0u) {
            uint32_t c = feed("t38020200\r");                   /* HOST_HEARTBEAT */
            ms_cycles += c;
            if (k == 40u) {
                hb_line = c;
            }
        }
        if (k > 100u && k % 10u == 0u) {
            for (node = 0; node < 4u; node++) {
                cmd[3] = hex[node];
                cmd[7] = hex[(k / 10u) & 0xFu];                  /* seq */
                ms_cycles += feed(cmd);
            }
        }
        t0 = cycles();
        fw_board_tick(now_us);
        dt = cycles() - t0;
        ms_cycles += dt;
        if (k > 100u) {
            busy_lo += ms_cycles;
            busy_hi += busy_lo >> 16;
            busy_lo &= 0xFFFFu;
            hist[dt / BUCKET < BUCKETS ? dt / BUCKET : BUCKETS - 1u]++;
            if (dt > max_tick) {
                max_tick = dt;
            }
            if (ms_cycles > max_ms) {
                max_ms = ms_cycles;
            }
        }
    }
    put_num(PSTR("ticks "), BENCH_TICKS - 101u);
    put_num(PSTR("median "), percentile(BENCH_TICKS - 101u, 500u));
    put_num(PSTR("p99 "), percentile(BENCH_TICKS - 101u, 990u));
    put_num(PSTR("max "), max_tick);
    put_num(PSTR("line_mean "), line_cycles / lines_in);
    put_num(PSTR("hb_line "), hb_line);
    put_num(PSTR("ms_max "), max_ms);
    /* busy share of the run in per mille: cycles / (ticks * F_CPU / 1000) */
    put_num(PSTR("load_permille "), (uint32_t)((((uint64_t)busy_hi << 16) + busy_lo) * 1000u
                                         / ((uint64_t)(BENCH_TICKS - 101u) * (F_CPU / 1000u))));
    put_num(PSTR("steps "), steps_issued);
    put_num(PSTR("frames "), frames_out);
    put('\n');
    {   /* where the time goes: single calls on the first stepper and the first load cell */
        fw_device_t *ax = &fw_board.dev[0], *lc = &fw_board.dev[4];
        fw_frame_t f = {0x110u, 8u, 0u, {1, 2, 3, 4, 5, 6, 7, 8}};
        struct bench_wire_motor0_status_t st = {123456, 100, 800};
        uint8_t buf[8];
        uint32_t t0;
        t0 = cycles(); ax->ops->send_status(ax, now_us); put_num(PSTR("ax_status "), cycles() - t0);
        t0 = cycles(); ax->ops->physics(ax, now_us, 1000u); put_num(PSTR("ax_physics "), cycles() - t0);
        t0 = cycles(); lc->ops->send_status(lc, now_us); put_num(PSTR("lc_status "), cycles() - t0);
        t0 = cycles(); lc->ops->physics(lc, now_us, 1000u); put_num(PSTR("lc_physics "), cycles() - t0);
        t0 = cycles(); fw_slcan_send(&line, &f); put_num(PSTR("slcan_send "), cycles() - t0);
        t0 = cycles(); bench_wire_motor0_status_pack(buf, &st, sizeof buf); put_num(PSTR("pack "), cycles() - t0);
        t0 = cycles(); (void)fw_f32_mul(0x359cfb26ul, 123456, 62500, 1); put_num(PSTR("f32_mul "), cycles() - t0);
        t0 = cycles(); (void)fw_fx_to_f32(123456, 1000000); put_num(PSTR("fx_to_f32 "), cycles() - t0);
        t0 = cycles(); fw_board_tick(now_us + 1000u); put_num(PSTR("tick_quiet "), cycles() - t0);
        put('\n');
    }
    while (!(UCSR0A & _BV(TXC0))) {
    }
    cli();
    sleep_cpu();                                                 /* simavr stops here */
    return 0;
}
