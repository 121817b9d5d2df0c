/* vlcpose VLC frame encoder: portable C99, no allocation, no platform dependency.
 *
 * Produces the on-air chip sequence of one frame as specified in docs/vlc-frame.md: an 8-chip
 * start-of-frame delimiter, then version (4 bits), luminaire id (16), P1 (3 x 22 bits), P2 - P1
 * (3 x 14), P4 - P1 (3 x 14), CRC-32C (32), Manchester coded ('0' -> 01, '1' -> 10), MSB first,
 * two's complement, millimetres. A transmitter repeats the sequence back to back.
 *
 * Compiled as C++ (an Arduino sketch), it also gives VLC_CHECK_CONFIG, the configuration's
 * compile-time check (below).
 */
#ifndef VLC_FRAME_H
#define VLC_FRAME_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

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

#ifdef __cplusplus
}

/* Compile-time checks of a transmitter's configuration (C++11, as the Arduino IDE compiles a
 * sketch): VLC_CHECK_CONFIG(VERTICES_MM, LUMINAIRE_ID) stops the build with a message where
 * vlc_encode would fail, and also where the vertices fit but no receiver would accept the
 * luminaire they describe, which vlcpose.vlc.encode refuses too (docs/vlc-frame.md, "What a
 * receiver accepts"). The receiver's test is done exactly, in integer square millimetres. */
namespace vlc_check {

typedef int32_t Vertices[4][3];

constexpr bool fits(int64_t value, unsigned width)
{
    return value >= -(INT64_C(1) << (width - 1u)) && value < (INT64_C(1) << (width - 1u));
}

/* Component `axis` of P(to) - P1. */
constexpr int64_t edge(const Vertices &v, int to, int axis)
{
    return (int64_t)v[to][axis] - v[0][axis];
}

/* P1 - P2 + P3 - P4 along `axis`, in 64 bits so that no int32_t entry can overflow it. */
constexpr int64_t skew(const Vertices &v, int axis)
{
    return (int64_t)v[0][axis] - v[1][axis] + v[2][axis] - v[3][axis];
}

constexpr bool parallelogram(const Vertices &v)
{
    return skew(v, 0) == 0 && skew(v, 1) == 0 && skew(v, 2) == 0;
}

constexpr bool p1_fits(const Vertices &v)
{
    return fits(v[0][0], 22u) && fits(v[0][1], 22u) && fits(v[0][2], 22u);
}

constexpr bool edges_fit(const Vertices &v)
{
    return fits(edge(v, 1, 0), 14u) && fits(edge(v, 1, 1), 14u) && fits(edge(v, 1, 2), 14u) &&
           fits(edge(v, 3, 0), 14u) && fits(edge(v, 3, 1), 14u) && fits(edge(v, 3, 2), 14u);
}

/* (P(a) - P1) . (P(b) - P1), vertices counted from 0: a = 1 is E2 = P2 - P1, a = 3 is E4. */
constexpr int64_t dot(const Vertices &v, int a, int b)
{
    return edge(v, a, 0) * edge(v, b, 0) + edge(v, a, 1) * edge(v, b, 1) + edge(v, a, 2) * edge(v, b, 2);
}

constexpr int64_t abs64(int64_t a) { return a < 0 ? -a : a; }

/* The receiver rebuilds P3 = P1 + E2 + E4 and accepts the luminaire if its area exceeds
 * tol x diagonal (it asks the same of each edge, which follows: area <= shorter edge x longer
 * edge <= shorter edge x diagonal), with area^2 = |E2|^2 |E4|^2 - (E2.E4)^2, the longer
 * diagonal^2 = |E2|^2 + |E4|^2 + 2 |E2.E4| and tol = max(2 mm, 0.2 % of the diagonal): tol^2 is
 * 4 mm^2 up to a 1 m diagonal and diagonal^2 / 250000 beyond. Bounded by the 14-bit edges, every
 * product fits in 64 bits; area^2 > diagonal^4 / 250000 is compared as area^2 > floor(diagonal^4
 * / 250000), the same for integers. */
constexpr bool accepted(int64_t area2, int64_t diagonal2)
{
    return diagonal2 <= 1000000 ? area2 > 4 * diagonal2 : area2 > diagonal2 * diagonal2 / 250000;
}

/* True where the edges do not fit: edges_fit reports those, and the products could overflow. */
constexpr bool receivable(const Vertices &v)
{
    return !edges_fit(v) || accepted(dot(v, 1, 1) * dot(v, 3, 3) - dot(v, 1, 3) * dot(v, 1, 3),
                                     dot(v, 1, 1) + dot(v, 3, 3) + 2 * abs64(dot(v, 1, 3)));
}

} /* namespace vlc_check */

#define VLC_CHECK_CONFIG(vertices_mm, luminaire_id)                                                           \
    static_assert(vlc_check::parallelogram(vertices_mm),                                                      \
                  #vertices_mm ": P1 - P2 + P3 - P4 must be 0 (a parallelogram, in the order P1..P4)");       \
    static_assert(vlc_check::p1_fits(vertices_mm), #vertices_mm ": P1 must be in [-2097152, 2097151] mm");    \
    static_assert(vlc_check::edges_fit(vertices_mm),                                                          \
                  #vertices_mm ": P2 - P1 and P4 - P1 must be in [-8192, 8191] mm on every axis");            \
    static_assert(vlc_check::receivable(vertices_mm),                                                         \
                  #vertices_mm ": a receiver would refuse this luminaire (its area not above the longer"      \
                               " diagonal x the larger of 2 mm and 0.2 % of that diagonal)");                 \
    static_assert((luminaire_id) >= 0 && (luminaire_id) <= 65535, #luminaire_id " must be in [0, 65535]")
#endif

#endif
