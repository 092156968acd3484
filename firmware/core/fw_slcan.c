/* slcan adapter end (see fw_slcan.h). */
#include "fw_device.h"
#include "fw_slcan.h"

static int hexval(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

static int parse_hex(const char *p, uint8_t n, uint32_t *out)
{
    uint32_t v = 0;
    uint8_t i;
    for (i = 0; i < n; i++) {
        int h = hexval(p[i]);
        if (h < 0) {
            return -1;
        }
        v = (v << 4) | (uint32_t)h;
    }
    *out = v;
    return 0;
}

/* a frame line (without its terminator) -> frame; -1 when garbled */
static int parse_frame(const char *l, uint8_t len, fw_frame_t *f)
{
    uint8_t idlen = (l[0] == 'T' || l[0] == 'R') ? 8u : 3u;
    uint8_t i;
    uint32_t v;
    f->flags = (uint8_t)((idlen == 8u ? FW_FRAME_EXTENDED : 0u) | ((l[0] == 'r' || l[0] == 'R') ? FW_FRAME_REMOTE : 0u));
    if (len < 1u + idlen + 1u || parse_hex(l + 1, idlen, &f->id) != 0) {
        return -1;
    }
    if (l[1 + idlen] < '0' || l[1 + idlen] > '8') {
        return -1;
    }
    f->dlc = (uint8_t)(l[1 + idlen] - '0');
    for (i = 0; i < 8u; i++) {
        f->data[i] = 0;
    }
    if (f->flags & FW_FRAME_REMOTE) {
        return 0;
    }
    if (len < 2u + idlen + 2u * f->dlc) {
        return -1;
    }
    for (i = 0; i < f->dlc; i++) {
        if (parse_hex(l + 2 + idlen + 2 * i, 2, &v) != 0) {
            return -1;
        }
        f->data[i] = (uint8_t)v;
    }
    return 0;
}

static void take_line(fw_slcan_t *s, uint32_t now)
{
    char c = s->line[0];
    if (c == 't' || c == 'T' || c == 'r' || c == 'R') {
        fw_frame_t f;
        if (!s->open) {
            fw_slcan_port_write("\a", 1);            /* a closed adapter does not transmit */
            return;
        }
        if (parse_frame(s->line, s->len, &f) != 0) {
            s->bad_lines++;
            return;
        }
        s->frames_in++;
        fw_board_receive(&f, now);
        return;
    }
    if (s->len == 0u) {
        return;                                       /* an empty command: no answer */
    }
    if (c == 'O' || c == 'L' || c == 'C') {
        s->open = c != 'C';
    } else if (c != 'S' && c != 's') {
        fw_slcan_port_write("\a", 1);
        return;
    }
    fw_slcan_port_write("\r", 1);
}

void fw_slcan_rx(fw_slcan_t *s, uint8_t byte, uint32_t now)
{
    if (byte == '\r' || byte == '\a') {
        s->line[s->len] = 0;
        take_line(s, now);
        s->len = 0;
        return;
    }
    if (s->len >= FW_SLCAN_LINE_MAX) {
        s->len = 0;                                   /* noise with no terminator: drop it, count one */
        s->bad_lines++;
    }
    s->line[s->len++] = (char)byte;
}

int fw_slcan_send(fw_slcan_t *s, const fw_frame_t *f)
{
    static const char digits[] = "0123456789ABCDEF";
    char out[1 + 8 + 1 + 16 + 1];
    uint8_t n = 0, i;
    if (!s->open) {
        s->not_forwarded++;
        return 1;
    }
    out[n++] = 't';
    out[n++] = digits[(f->id >> 8) & 0xFu];
    out[n++] = digits[(f->id >> 4) & 0xFu];
    out[n++] = digits[f->id & 0xFu];
    out[n++] = (char)('0' + f->dlc);
    for (i = 0; i < f->dlc; i++) {
        out[n++] = digits[f->data[i] >> 4];
        out[n++] = digits[f->data[i] & 0xFu];
    }
    out[n++] = '\r';
    fw_slcan_port_write(out, n);
    return 0;
}
