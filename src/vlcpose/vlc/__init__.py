"""The VLC link: frame format, transmitter chips, camera receiver (docs/vlc-frame.md)."""

from ..errors import VlcError
from .frame import FRAME_CHIPS, encode
from .receiver import Packet, decode, find_transmitter
from .rolling_shutter import decode_rolling_shutter, rolling_shutter_frames

__all__ = [
    "FRAME_CHIPS",
    "Packet",
    "VlcError",
    "decode",
    "decode_rolling_shutter",
    "encode",
    "find_transmitter",
    "rolling_shutter_frames",
]
