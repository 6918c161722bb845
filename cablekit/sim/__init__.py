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

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "interaction": (
            "Grasp",
            "InteractionConfig",
            "Recording",
            "grasp_at_point",
            "make_grasp",
            "record_interaction",
        ),
        "render": (
            "OffscreenRenderer",
            "RenderedImages",
            "RenderSettings",
        ),
        "scene": (
            "SceneConfig",
            "TaskBoardScene",
            "build_scene",
        ),
        "writer": (
            "GroundTruthConfig",
            "recording_sequence",
            "sequence_metadata",
            "write_recording",
        ),
    },
)
