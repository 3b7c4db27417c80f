"""Reading motion-capture recordings (ROS 1/2 bags, Motive CSV, C3D) into a Recording."""

from mimic.recording.model import BodyTrack, Recording

__all__ = ["BodyTrack", "Recording"]
