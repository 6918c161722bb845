"""Domain-randomised training data for the learned cable mask (issue 11).

:func:`write_mask_dataset` renders photos of random cable scenes (MuJoCo,
no physics) with exact cable and instance masks; :func:`read_mask_dataset`
opens such a folder; :func:`contact_sheet` tiles some of its images.
"""

from cablekit.sim.masks.dataset import (
    INDEX_FILE,
    MaskDataset,
    MaskDatasetConfig,
    MaskSample,
    generate_chunk,
    read_mask_dataset,
    write_mask_dataset,
)
from cablekit.sim.masks.photo import PhotoConfig
from cablekit.sim.masks.sheet import contact_sheet

__all__ = [
    "INDEX_FILE",
    "MaskDataset",
    "MaskDatasetConfig",
    "MaskSample",
    "PhotoConfig",
    "contact_sheet",
    "generate_chunk",
    "read_mask_dataset",
    "write_mask_dataset",
]
