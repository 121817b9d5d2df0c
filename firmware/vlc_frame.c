#include "vlc_frame.h"

uint32_t vlc_crc32c_bits(const uint8_t *bits, unsigned count)
{
    uint32_t crc = 0xFFFFFFFFu;
    unsigned k;
    for (k = 0; k < count; ++k) {
        uint32_t top = ((crc >> 31) & 1u) ^ (uint32_t)(bits[k] & 1u);
        crc <<= 1;
        if (top) {
            crc ^= 0x1EDC6F41u;
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

/* Appends `width` bits of `value` (two's complement), MSB first; returns the new length. */
static unsigned put_bits(uint8_t *bits, unsigned length, int32_t value, unsigned width)
{
    uint32_t raw = (uint32_t)value;
    unsigned k;
    for (k = 0; k < width; ++k) {
        bits[length + k] = (uint8_t)((raw >> (width - 1u - k)) & 1u);
    }
    return length + width;
}

static int fits(int32_t value, unsigned width)
{
    int32_t limit = (int32_t)1 << (width - 1u);
    return value >= -limit && value < limit;
}

enum vlc_status vlc_encode(const int32_t vertices_mm[4][3], uint16_t luminaire_id, uint8_t chips[VLC_FRAME_CHIPS])
{
    static const uint8_t sfd[VLC_SFD_CHIPS] = {1, 1, 1, 1, 0, 0, 0, 0};
    uint8_t bits[VLC_FRAME_BITS];
    unsigned length = 0, k;
    int axis;
    uint32_t crc;

    for (axis = 0; axis < 3; ++axis) {
        if (vertices_mm[0][axis] - vertices_mm[1][axis] + vertices_mm[2][axis] - vertices_mm[3][axis] != 0) {
            return VLC_NOT_PARALLELOGRAM;
        }
        if (!fits(vertices_mm[0][axis], 22u)) {
            return VLC_P1_OUT_OF_RANGE;
        }
        if (!fits(vertices_mm[1][axis] - vertices_mm[0][axis], 14u) ||
            !fits(vertices_mm[3][axis] - vertices_mm[0][axis], 14u)) {
            return VLC_EDGE_OUT_OF_RANGE;
        }
    }
    length = put_bits(bits, length, (int32_t)VLC_VERSION, 4u);
    length = put_bits(bits, length, (int32_t)luminaire_id, 16u);
    for (axis = 0; axis < 3; ++axis) {
        length = put_bits(bits, length, vertices_mm[0][axis], 22u);
    }
    for (axis = 0; axis < 3; ++axis) {
        length = put_bits(bits, length, vertices_mm[1][axis] - vertices_mm[0][axis], 14u);
    }
    for (axis = 0; axis < 3; ++axis) {
        length = put_bits(bits, length, vertices_mm[3][axis] - vertices_mm[0][axis], 14u);
    }
    crc = vlc_crc32c_bits(bits, length);
    for (k = 0; k < 32u; ++k) {
        bits[length + k] = (uint8_t)((crc >> (31u - k)) & 1u);
    }
    for (k = 0; k < VLC_SFD_CHIPS; ++k) {
        chips[k] = sfd[k];
    }
    for (k = 0; k < VLC_FRAME_BITS; ++k) {
        chips[VLC_SFD_CHIPS + 2u * k] = bits[k];
        chips[VLC_SFD_CHIPS + 2u * k + 1u] = (uint8_t)(1u - bits[k]);
    }
    return VLC_OK;
}
