"""One tiny simulated CMCor sequence per test process, shared by the modules that need one.

``cablekit simulate sequence --width 64 --height 36 --frames-per-period 4``
(68 images, two actions, depth, arm masks, grasped segment), written once under
the session's temporary folder and reused by later callers in the same process.
"""

from __future__ import annotations

from pathlib import Path

from cablekit.cli import main
from cablekit.io import is_complete_sequence
from cablekit.sim.interaction import InteractionConfig

#: A short interaction (one period of 8 frames) for tests that drive the simulator directly.
TINY = InteractionConfig(
    frames_per_period=8,
    periods=1,
    approach_frames=3,
    grasp_frames=2,
    release_frames=2,
    retract_frames=4,
    target_settle=0.5,
)


def tiny_sequence_dir(tmp_path_factory, seed: int = 0) -> Path:
    """The folder of the tiny simulated sequence of ``seed`` (simulated on first use)."""
    out = tmp_path_factory.getbasetemp() / f"tiny_sim_seed{seed}"
    if not is_complete_sequence(out):
        code = main(
            ["simulate", "sequence", "--out", str(out), "--width", "64", "--height", "36",
             "--frames-per-period", "4", "--flow-every", "0", "--seed", str(seed)]
        )  # fmt: skip
        assert code == 0
    return out
