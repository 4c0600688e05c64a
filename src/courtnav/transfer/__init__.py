"""Warps between the court (task space) and the expert broadcast image space."""

from courtnav.transfer.warps import ball_to_image, chair_to_image, image_to_court

__all__ = ["ball_to_image", "chair_to_image", "image_to_court"]
