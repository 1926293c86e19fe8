"""Files: images, tables (CSV), JSON, provenance; every write is atomic."""

from .atomic import OutputSet, atomic_write_bytes
from .checkpoint import read_checkpoint, write_checkpoint
from .images import IMAGE_SUFFIXES, encode_image, read_image, write_image
from .frames import CHANNELS, FrameSelection, count_frames, iter_frames, iter_indexed_frames, select_channel
from .tables import encode_csv, read_table, write_table
from .jsonio import encode_json, read_json, write_json
from .provenance import file_sha256, provenance
from .video import VIDEO_SUFFIXES, video_frame_rate

__all__ = [
    "atomic_write_bytes",
    "CHANNELS",
    "count_frames",
    "encode_csv",
    "encode_image",
    "encode_json",
    "file_sha256",
    "FrameSelection",
    "IMAGE_SUFFIXES",
    "iter_frames",
    "iter_indexed_frames",
    "OutputSet",
    "provenance",
    "read_checkpoint",
    "read_image",
    "read_json",
    "read_table",
    "select_channel",
    "VIDEO_SUFFIXES",
    "video_frame_rate",
    "write_checkpoint",
    "write_image",
    "write_json",
    "write_table",
]
