"""Defender policies: hand-made (scripted) baselines; learned actors live beside them."""

from .scripted import SCRIPTED, accel_to_action, make_scripted

__all__ = ["SCRIPTED", "accel_to_action", "make_scripted"]
