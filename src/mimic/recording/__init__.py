"""Reading motion-capture recordings (ROS 1/2 bags, Motive CSV, C3D) into a Recording."""

from mimic.recording.inspect import summarize_recording, summarize_track
from mimic.recording.model import BodyTrack, Recording
from mimic.recording.reader import detect_format, read_recording

__all__ = [
    "BodyTrack",
    "Recording",
    "detect_format",
    "read_recording",
    "summarize_recording",
    "summarize_track",
]
