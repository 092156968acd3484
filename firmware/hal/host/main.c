/* Host HAL: the board as a process on a pseudo-terminal, speaking slcan like a USB-serial board.

       fw_host_board BOARD_FILE [--tty PATH] [--seed N]

   Without --tty it opens a new pseudo-terminal and prints "tty <path>" on stdout once it serves; with
   --tty it serves an existing terminal.  The core ticks every 1 ms on CLOCK_MONOTONIC (late ticks are
   caught up one by one, as a timer interrupt backlog would be).  SIGINT/SIGTERM stop it; it prints its
   line counters on stderr.  BOARD_FILE is written by `vsbench firmware run` (firmware/tools/board.py). */
#define _XOPEN_SOURCE 700
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include "fw_device.h"
#include "fw_hal.h"
#include "fw_slcan.h"
#include "plant.h"

#define TICK_US 1000u
#define MAX_CATCH_UP_TICKS 200u
#define OUT_BYTES (64u * 1024u)

static fw_device_desc_t descs[FW_MAX_DEVICES];
static plant_params_t plant_params[FW_MAX_DEVICES];
static uint8_t class_ids[FW_MAX_DEVICES];
static uint8_t n_devices;
static char board_name[64] = "board";

static fw_slcan_t line;
static int line_fd = -1;
static char out_buf[OUT_BYTES];
static size_t out_len;
static unsigned long out_dropped;
static volatile sig_atomic_t stop;
static struct timespec t_origin;

uint32_t fw_hal_now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((ts.tv_sec - t_origin.tv_sec) * 1000000L + (ts.tv_nsec - t_origin.tv_nsec) / 1000L);
}

void fw_slcan_port_write(const char *buf, uint8_t n)
{
    if (out_len + n > OUT_BYTES) {
        out_dropped++;                               /* the host is not reading: the UART overruns */
        return;
    }
    memcpy(out_buf + out_len, buf, n);
    out_len += n;
}

int fw_hal_send(const fw_frame_t *frame)
{
    return fw_slcan_send(&line, frame);
}

static void flush_out(void)
{
    while (out_len > 0u) {
        ssize_t n = write(line_fd, out_buf, out_len);
        if (n <= 0) {
            return;                                  /* EAGAIN: the terminal's buffer is full, try next tick */
        }
        memmove(out_buf, out_buf + n, out_len - (size_t)n);
        out_len -= (size_t)n;
    }
}

static int fail(const char *file, int lineno, const char *what)
{
    fprintf(stderr, "fw_host_board: %s:%d: %s\n", file, lineno, what);
    return -1;
}

static int load_board(const char *path)
{
    FILE *f = fopen(path, "r");
    char buf[256];
    int lineno = 0;
    if (!f) {
        fprintf(stderr, "fw_host_board: cannot open %s: %s\n", path, strerror(errno));
        return -1;
    }
    while (fgets(buf, sizeof buf, f)) {
        char word[16];
        lineno++;
        if (buf[0] == '#' || sscanf(buf, "%15s", word) != 1) {
            continue;
        }
        if (strcmp(word, "board") == 0) {
            if (sscanf(buf, "board %63s", board_name) != 1) {
                fclose(f);
                return fail(path, lineno, "board: expected a name");
            }
        } else if (strcmp(word, "device") == 0) {
            unsigned cls, node;
            unsigned long hb, st, wd;
            long m0, m1, m2;
            fw_device_desc_t *d;
            if (n_devices >= FW_MAX_DEVICES) {
                fclose(f);
                return fail(path, lineno, "more devices than FW_MAX_DEVICES");
            }
            if (sscanf(buf, "device %u %u %lx %lx %lx %ld %ld %ld", &cls, &node, &hb, &st, &wd, &m0, &m1, &m2) != 8
                || node >= FW_MAX_NODES) {
                fclose(f);
                return fail(path, lineno, "device: expected CLASS NODE HB ST WD M0 M1 M2");
            }
            d = &descs[n_devices];
            d->class_id = (uint8_t)cls;
            d->node = (uint8_t)node;
            d->period_bits[0] = (uint32_t)hb;
            d->period_bits[1] = (uint32_t)st;
            d->period_bits[2] = (uint32_t)wd;
            d->model[0] = (int32_t)m0;
            d->model[1] = (int32_t)m1;
            d->model[2] = (int32_t)m2;
            class_ids[n_devices] = (uint8_t)cls;
            n_devices++;
        } else if (strcmp(word, "init") == 0 || strcmp(word, "plant") == 0) {
            fw_device_desc_t *d = &descs[n_devices - 1];
            unsigned idx;
            if (n_devices == 0) {
                fclose(f);
                return fail(path, lineno, "init/plant before any device");
            }
            if (word[0] == 'i') {
                unsigned long bits;
                if (sscanf(buf, "init %u %lx", &idx, &bits) != 2 || idx >= FW_MAX_PARAMS || d->n_init >= FW_MAX_PARAMS) {
                    fclose(f);
                    return fail(path, lineno, "init: expected INDEX BITS");
                }
                d->init[d->n_init].index = (uint8_t)idx;
                d->init[d->n_init].bits = (uint32_t)bits;
                d->n_init++;
            } else {
                double v;
                if (sscanf(buf, "plant %u %lf", &idx, &v) != 2 || idx >= PLANT_KEYS) {
                    fclose(f);
                    return fail(path, lineno, "plant: expected KEY VALUE");
                }
                plant_params[n_devices - 1].k[idx] = v;
            }
        } else {
            fclose(f);
            return fail(path, lineno, "unknown record");
        }
    }
    fclose(f);
    if (n_devices == 0) {
        fprintf(stderr, "fw_host_board: %s: no devices\n", path);
        return -1;
    }
    return 0;
}

static int make_raw(int fd)
{
    struct termios tio;
    if (tcgetattr(fd, &tio) != 0) {
        return -1;
    }
    cfmakeraw(&tio);
    return tcsetattr(fd, TCSANOW, &tio);
}

static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

int main(int argc, char **argv)
{
    const char *tty = NULL;
    char slave_path[128] = "";
    int slave_fd = -1, i;
    unsigned long seed = 0;
    uint32_t next_tick, last_tick;
    struct sigaction sa;
    if (argc < 2) {
        fprintf(stderr, "usage: fw_host_board BOARD_FILE [--tty PATH] [--seed N]\n");
        return 2;
    }
    for (i = 2; i < argc; i++) {
        if (strcmp(argv[i], "--tty") == 0 && i + 1 < argc) {
            tty = argv[++i];
        } else if (strcmp(argv[i], "--seed") == 0 && i + 1 < argc) {
            seed = strtoul(argv[++i], NULL, 10);
        } else {
            fprintf(stderr, "fw_host_board: unknown argument %s\n", argv[i]);
            return 2;
        }
    }
    if (load_board(argv[1]) != 0) {
        return 2;
    }
#ifdef __linux__
    prctl(PR_SET_PDEATHSIG, SIGTERM);                /* the board stops with the process that started it */
#endif
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    if (tty) {
        line_fd = open(tty, O_RDWR | O_NOCTTY | O_NONBLOCK);
        if (line_fd < 0 || make_raw(line_fd) != 0) {
            fprintf(stderr, "fw_host_board: cannot open %s: %s\n", tty, strerror(errno));
            return 1;
        }
        snprintf(slave_path, sizeof slave_path, "%s", tty);
    } else {
        line_fd = posix_openpt(O_RDWR | O_NOCTTY);
        if (line_fd < 0 || grantpt(line_fd) != 0 || unlockpt(line_fd) != 0 || ptsname(line_fd) == NULL) {
            fprintf(stderr, "fw_host_board: cannot open a pseudo-terminal: %s\n", strerror(errno));
            return 1;
        }
        snprintf(slave_path, sizeof slave_path, "%s", ptsname(line_fd));
        /* keep the terminal end open ourselves: the line exists (raw, no echo) before and between hosts */
        slave_fd = open(slave_path, O_RDWR | O_NOCTTY);
        if (slave_fd < 0 || make_raw(slave_fd) != 0) {
            fprintf(stderr, "fw_host_board: cannot open %s: %s\n", slave_path, strerror(errno));
            return 1;
        }
        fcntl(line_fd, F_SETFL, fcntl(line_fd, F_GETFL) | O_NONBLOCK);
    }
    clock_gettime(CLOCK_MONOTONIC, &t_origin);
    plant_init(n_devices, class_ids, plant_params, (uint32_t)seed);
    fw_board_init(descs, n_devices, fw_hal_now_us());
    printf("tty %s\n", slave_path);
    fflush(stdout);
    next_tick = fw_hal_now_us() + TICK_US;
    last_tick = fw_hal_now_us();
    while (!stop) {
        uint32_t now = fw_hal_now_us();
        int wait_ms = (int32_t)(next_tick - now) > 0 ? (int)((next_tick - now + 999u) / 1000u) : 0;
        struct pollfd p;
        unsigned k = 0;
        p.fd = line_fd;
        p.events = POLLIN | (out_len ? POLLOUT : 0);
        p.revents = 0;
        if (poll(&p, 1, wait_ms) > 0 && (p.revents & POLLIN)) {
            unsigned char in[4096];
            ssize_t n = read(line_fd, in, sizeof in);
            ssize_t j;
            now = fw_hal_now_us();
            for (j = 0; j < n; j++) {
                fw_slcan_rx(&line, in[j], now);
            }
        }
        now = fw_hal_now_us();
        while ((int32_t)(now - next_tick) >= 0 && k++ < MAX_CATCH_UP_TICKS) {
            plant_step((next_tick - last_tick) * 1e-6, next_tick * 1e-6);
            fw_board_tick(next_tick);
            last_tick = next_tick;
            next_tick += TICK_US;
        }
        if ((int32_t)(now - next_tick) >= 0) {
            next_tick = now + TICK_US;               /* far behind (suspended): resume, do not burst */
        }
        flush_out();
    }
    fprintf(stderr, "fw_host_board: %s stopped: %lu frame lines in, %lu garbled lines, %lu frames not forwarded "
            "(channel closed), %lu writes dropped\n", board_name, (unsigned long)line.frames_in,
            (unsigned long)line.bad_lines, (unsigned long)line.not_forwarded, out_dropped);
    if (slave_fd >= 0) {
        close(slave_fd);
    }
    close(line_fd);
    return 0;
}
