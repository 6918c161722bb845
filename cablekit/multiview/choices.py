"""The choices of the multi-view options, importable without SciPy or OpenCV
(``cablekit reconstruct --help`` needs only these)."""

#: Where ``reconstruct CAPTURE`` takes a view's cable mask from when it has none.
MASK_SOURCES = ("learned", "colour")
#: How points of the reference view are matched in the other views (Sec. III-C).
CORRESPONDENCES = ("epipolar", "same_parameter")
#: Where the study takes its cable masks from.
STUDY_MASKS = ("truth", "colour", "learned")
