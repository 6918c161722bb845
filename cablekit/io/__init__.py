"""On-disk formats: CMCor sequences and annotations, images, optical flow files.

The only package (besides :mod:`cablekit.commands`) that touches files.
"""

from cablekit.io.cmcor import (
    ACTIONS_FILE,
    ANNOTATIONS_DIR,
    BUFFERS_DIR,
    GRASPED_SEGMENT_FILE,
    MULTIGRASP_FILE,
    SPLITS,
    Annotation,
    CMCorDataset,
    SequenceWriter,
    annotation_path,
    is_complete_sequence,
    parse_actions_file,
    read_annotation,
    read_multigrasp,
    read_sequence,
    write_annotation,
    write_multigrasp,
    write_sequence,
)
from cablekit.io.flo import read_flo, write_flo
from cablekit.io.images import (
    atomic_directory,
    atomic_path,
    move_into_place,
    read_depth,
    read_image_rgb,
    read_mask,
    read_png_header,
    write_depth,
    write_image_rgb,
    write_mask,
)
from cablekit.io.tables import write_csv

__all__ = [
    "ACTIONS_FILE",
    "ANNOTATIONS_DIR",
    "BUFFERS_DIR",
    "GRASPED_SEGMENT_FILE",
    "MULTIGRASP_FILE",
    "SPLITS",
    "Annotation",
    "CMCorDataset",
    "SequenceWriter",
    "annotation_path",
    "atomic_directory",
    "atomic_path",
    "is_complete_sequence",
    "move_into_place",
    "parse_actions_file",
    "read_annotation",
    "read_depth",
    "read_flo",
    "read_image_rgb",
    "read_mask",
    "read_multigrasp",
    "read_png_header",
    "read_sequence",
    "write_annotation",
    "write_csv",
    "write_depth",
    "write_flo",
    "write_image_rgb",
    "write_mask",
    "write_multigrasp",
    "write_sequence",
]
