/* The device table an MCU build compiles in (generated per board by firmware/tools/board.py). */
#ifndef FW_BOARD_TABLE_H
#define FW_BOARD_TABLE_H

#include "fw_device.h"

extern const FW_ROM fw_device_desc_t fw_board_descs[];
extern const uint8_t fw_board_n;

#endif
