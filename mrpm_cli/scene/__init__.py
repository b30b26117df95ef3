"""The batched MRPE scene."""

from .mrpe import MRPE, SceneState, StepEvents

__all__ = ["MRPE", "SceneState", "StepEvents"]
