/* vlcpose VLC frame encoder: portable C99, no allocation, no platform dependency.
 *
 * Produces the on-air chip sequence of one frame as specified in docs/vlc-frame.md: an 8-chip
 * start-of-frame delimiter, then version (4 bits), luminaire id (16), P1 (3 x 22 bits), P2 - P1
 * (3 x 14), P4 - P1 (3 x 14), CRC-32C (32), Manchester coded ('0' -> 01, '1' -> 10), MSB first,
 * two's complement, millimetres. A transmitter repeats the sequence back to back.
 */
#ifndef VLC_FRAME_H
#define VLC_FRAME_H

#include <stdint.h>

#define VLC_VERSION 1u
#define VLC_PAYLOAD_BITS 170u
#define VLC_FRAME_BITS 202u
#define VLC_SFD_CHIPS 8u
#define VLC_FRAME_CHIPS (VLC_SFD_CHIPS + 2u * VLC_FRAME_BITS) /* 412 */

enum vlc_status {
    VLC_OK = 0,
    VLC_P1_OUT_OF_RANGE = 1,   /* a P1 coordinate outside +-2097.152 m */
    VLC_EDGE_OUT_OF_RANGE = 2, /* an edge component outside +-8.192 m */
    VLC_NOT_PARALLELOGRAM = 3  /* P1 - P2 + P3 - P4 != 0 (vertices in millimetres) */
};

/* CRC-32C (Castagnoli, polynomial 0x1EDC6F41), MSB first, init and final xor 0xFFFFFFFF, over
 * `count` bits taken from `bits` (one bit per byte, 0 or 1). */
uint32_t vlc_crc32c_bits(const uint8_t *bits, unsigned count);

/* Chips of one frame from the luminaire's vertices P1..P4 in millimetres (broadcast order).
 * Writes VLC_FRAME_CHIPS chips (0 or 1, 1 = LED on) to `chips`. */
enum vlc_status vlc_encode(const int32_t vertices_mm[4][3], uint16_t luminaire_id, uint8_t chips[VLC_FRAME_CHIPS]);

#endif
