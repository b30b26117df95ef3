"""Defender policies: hand-made (scripted) baselines; learned actors live beside them."""

from .intercept import accel_to_action
from .scripted import SCRIPTED, make_scripted

__all__ = ["SCRIPTED", "accel_to_action", "make_scripted"]
