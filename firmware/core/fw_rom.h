/* Where constant tables live: flash on an AVR (read through the __flash address space), ordinary
   const data everywhere else (a Cortex-M or a PC reads flash/ROM through the normal address space). */
#ifndef FW_ROM_H
#define FW_ROM_H
#if defined(__AVR__) && defined(__FLASH)
#define FW_ROM __flash
#else
#define FW_ROM
#endif
#endif
