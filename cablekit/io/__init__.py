"""On-disk formats: CMCor sequences and annotations, images, optical flow, JSON files.

The only package (besides :mod:`cablekit.commands`) that touches files.
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "cmcor": (
            "ACTIONS_FILE",
            "ANNOTATIONS_DIR",
            "BUFFERS_DIR",
            "GRASPED_SEGMENT_FILE",
            "MULTIGRASP_FILE",
            "SPLITS",
            "Annotation",
            "CMCorDataset",
            "SequenceWriter",
            "annotation_dir",
            "annotation_path",
            "is_complete_sequence",
            "parse_actions_file",
            "read_annotation",
            "read_multigrasp",
            "read_sequence",
            "write_annotation",
            "write_multigrasp",
            "write_sequence",
        ),
        "flo": (
            "read_flo",
            "read_flow_file",
            "read_flow_npz",
            "write_flo",
            "write_flow_npz",
        ),
        "images": (
            "atomic_directory",
            "atomic_path",
            "check_output_folder",
            "move_into_place",
            "output_folder",
            "read_depth",
            "read_image_rgb",
            "read_mask",
            "read_png_header",
            "stale_temporaries",
            "write_depth",
            "write_image_rgb",
            "write_mask",
        ),
        "jsonio": (
            "finite_array",
            "read_json",
            "write_json",
        ),
        "tables": ("write_csv",),
    },
)
