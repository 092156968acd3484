/* The adapter end of an slcan (Lawicel) serial line, as a USB-CAN adapter or a serial board plays it:
   answers the host's O / L / C / S commands with \r (anything else \a), passes frame lines to the board
   only while the channel is open (refused with \a while closed), and forwards the board's frames only
   while open.  Garbled lines (bad hex, fewer data digits than the DLC, a DLC above 8, more than
   FW_SLCAN_LINE_MAX bytes without a terminator) are dropped and counted, never acted on. */
#ifndef FW_SLCAN_H
#define FW_SLCAN_H

#include <stdint.h>
#include "fw_frame.h"

#define FW_SLCAN_LINE_MAX 64

typedef struct {
    char line[FW_SLCAN_LINE_MAX + 1];
    uint8_t len;
    uint8_t open;
    uint32_t bad_lines;         /* garbled lines dropped */
    uint32_t frames_in;         /* frame lines handed to the board */
    uint32_t not_forwarded;     /* board frames dropped while the host had the channel closed */
} fw_slcan_t;

/* the serial port's writer (provided by the HAL that owns the line) */
void fw_slcan_port_write(const char *buf, uint8_t n);

void fw_slcan_rx(fw_slcan_t *s, uint8_t byte, uint32_t now);
/* format and write one frame if the channel is open; 0 when written */
int fw_slcan_send(fw_slcan_t *s, const fw_frame_t *f);

#endif
