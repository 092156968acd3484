/* One classic CAN frame as the core sees it (from a CAN controller or an slcan line). */
#ifndef FW_FRAME_H
#define FW_FRAME_H

#include <stdint.h>

#define FW_FRAME_EXTENDED 0x01u
#define FW_FRAME_REMOTE 0x02u

typedef struct {
    uint32_t id;        /* 11-bit, or 29-bit with FW_FRAME_EXTENDED */
    uint8_t dlc;        /* 0..8 */
    uint8_t flags;
    uint8_t data[8];
} fw_frame_t;

#endif
