"""cablekit.sim: MuJoCo stand-in for the robot cell of the MCor paper (Sec. IV-V).

Building blocks (import from the modules):

- :mod:`cablekit.sim.cables`: bending-stiff cables as 1D ``flexcomp`` rods
  (:class:`~cablekit.sim.cables.CableSpec`, ``cable_mjcf``, ``bind_cables``,
  ``cable_vertices``, ``vertex_body``, ``add_cable_capsules``).
- :mod:`cablekit.sim.render`: one reused offscreen renderer (EGL, OSMesa
  fallback) giving RGB, metric depth and cable instance ids for any
  :class:`cablekit.camera.Camera`.
- :mod:`cablekit.sim.textures`: the four procedural backgrounds of Table I.

The task-board pipeline::

    import numpy as np
    from cablekit.sim import (SceneConfig, InteractionConfig, build_scene, make_grasp,
                              record_interaction, write_recording, recording_sequence)

    scene = build_scene(SceneConfig(width=640, height=360), np.random.default_rng(0))
    scene.settle()
    grasp = make_grasp(scene, cable=0, vertex=20)      # or grasp_at_point(scene, xyz)
    recording = record_interaction(scene, grasp, InteractionConfig())
    write_recording(path, scene, recording)            # CMCor folder + ground_truth/
    # or: sequence = recording_sequence(scene, recording)   (in memory)
    # the scene is now in the state after the target image: grasp again (multi-grasp)

:mod:`cablekit.sim.dataset` builds whole datasets (``cablekit simulate dataset``).
World frame = robot base frame; ``robot_base_to_camera_transform =
scene.camera.camera_T_world``.
"""

from importlib import import_module

#: Where each public name lives; imported on first use, so that ``import cablekit.sim.X``
#: (e.g. the command line's option lists) does not load MuJoCo and SciPy.
_EXPORTS = {
    "Grasp": "interaction",
    "InteractionConfig": "interaction",
    "Recording": "interaction",
    "grasp_at_point": "interaction",
    "make_grasp": "interaction",
    "record_interaction": "interaction",
    "OffscreenRenderer": "render",
    "RenderedImages": "render",
    "RenderSettings": "render",
    "SceneConfig": "scene",
    "TaskBoardScene": "scene",
    "build_scene": "scene",
    "GroundTruthConfig": "writer",
    "recording_sequence": "writer",
    "sequence_metadata": "writer",
    "write_recording": "writer",
}


def __getattr__(name: str) -> object:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'cablekit.sim' has no attribute {name!r}")
    return getattr(import_module(f"cablekit.sim.{module}"), name)


__all__ = [
    "Grasp",
    "GroundTruthConfig",
    "InteractionConfig",
    "OffscreenRenderer",
    "Recording",
    "RenderSettings",
    "RenderedImages",
    "SceneConfig",
    "TaskBoardScene",
    "build_scene",
    "grasp_at_point",
    "make_grasp",
    "record_interaction",
    "recording_sequence",
    "sequence_metadata",
    "write_recording",
]
