/* Test harness: the firmware's slcan adapter end (firmware/core/fw_slcan.c) on the bytes of stdin.  Prints
   every answer byte written to the line as "W <hex>", every frame handed to the board as
   "F <id> <dlc> <flags> <data hex>", and at the end "S <bad lines> <frames in> <not forwarded>" after
   sending one frame (id 0x150, 2 bytes) through fw_slcan_send; an "@" in the input sends that frame. */
#include <stdio.h>

#include "fw_device.h"
#include "fw_slcan.h"

static fw_slcan_t line;

void fw_slcan_port_write(const char *buf, uint8_t n)
{
    uint8_t i;
    printf("W ");
    for (i = 0; i < n; i++) {
        printf("%02x", (unsigned)(unsigned char)buf[i]);
    }
    printf("\n");
}

void fw_board_receive(const fw_frame_t *f, uint32_t now)
{
    uint8_t i;
    (void)now;
    printf("F %lx %u %u ", (unsigned long)f->id, f->dlc, f->flags);
    for (i = 0; i < f->dlc && !(f->flags & FW_FRAME_REMOTE); i++) {
        printf("%02x", f->data[i]);
    }
    printf("\n");
}

int main(void)
{
    int c;
    fw_frame_t f = {0x150u, 2u, 0u, {0xABu, 0x01u, 0, 0, 0, 0, 0, 0}};
    while ((c = getchar()) != EOF) {
        if (c == '@') {
            fw_slcan_send(&line, &f);
        } else {
            fw_slcan_rx(&line, (uint8_t)c, 0u);
        }
    }
    printf("S %lu %lu %lu\n", (unsigned long)line.bad_lines, (unsigned long)line.frames_in,
           (unsigned long)line.not_forwarded);
    return 0;
}
