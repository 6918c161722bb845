"""Cable mask of a photo with the shipped learned model (ONNX on the CPU).

Usage::

    python docs/examples/mask_photo.py IMAGE OUT_PNG

Writes the 8-bit mask (255 = cable) as ``cablekit mask`` does and prints how
much of the image is cable and how many separate pieces the mask has.
"""

import sys

from scipy import ndimage

from cablekit.detect.learned import CableMaskModel, InferenceConfig
from cablekit.io import read_image_rgb, write_mask


def main(image: str, out: str) -> None:
    rgb = read_image_rgb(image)
    model = CableMaskModel(config=InferenceConfig(threads=1))
    probability = model.probability(rgb)  # (H, W) float32 in [0, 1]
    mask = probability > 0.5  # cablekit mask's --threshold
    _, pieces = ndimage.label(mask)
    print(f"{rgb.shape[1]}x{rgb.shape[0]}: {mask.mean():.1%} cable, {pieces} connected pieces")
    write_mask(out, mask)


if __name__ == "__main__":
    main(*sys.argv[1:3])
