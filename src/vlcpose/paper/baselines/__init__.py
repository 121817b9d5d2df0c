"""The two baselines the paper compares against (Section VI-A): P4L [32] and eCA-RSSR [16]."""

from .ecarssr import EcaRssrModel, ecarssr_positions, received_power
from .p4l import p4l_poses

__all__ = ["EcaRssrModel", "ecarssr_positions", "p4l_poses", "received_power"]
