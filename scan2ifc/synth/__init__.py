"""Synthetic stairwell scenes, a virtual laser scanner and their ground truth.

>>> from scan2ifc.synth import simulate
>>> scan = simulate("half_turn", seed=7, n_points=20_000)   # doctest: +SKIP
>>> scan.cloud.attributes["label"]                           # doctest: +SKIP

``build_scene`` makes a two-storey building block (stairwell(s), corridor,
furniture, columns) as a labelled triangle mesh with the exact
:class:`~scan2ifc.types.StairParameters` of every staircase; ``scan_scene`` /
``scan_mesh`` scan it (or any mesh) like a TLS, mobile scanner or RGB-D camera;
``simulate(mode="rough")`` makes a rough survey (stations near the stair, people, a data
gap, stray returns), ``mode="elevation"`` a 2.5D elevation map, ``mode="rgbd",
camera="foot"`` a depth frame from a flight's foot; ``build_scene(variety=True)`` draws
more stair styles; ``write_truth`` / ``read_truth`` store the truth as versioned JSON
(``scan2ifc/schemas/truth.schema.json``).
"""

from .elevation import elevation_map
from .rough import RoughSettings, rough_survey
from .scanner import (
    SCANNERS,
    GapBox,
    Mover,
    ScannerModel,
    class_colors,
    scan_mesh,
    stations_around,
)
from .scene import STAIR_TYPE_NAMES, Scene, build_scene
from .simulate import (
    SimulatedScan,
    foot_camera,
    scan_scene,
    scene_stations,
    simulate,
    write_scan,
)
from .staircase import STAIR_KINDS, StairDesign, sample_design
from .truth import make_truth, read_truth, schema_path, stairs_from_truth, write_truth

__all__ = [
    "simulate", "build_scene", "scan_scene", "scan_mesh", "write_truth", "read_truth", "stairs_from_truth",
    "write_scan", "make_truth", "stations_around", "class_colors", "schema_path", "scene_stations", "Scene", "SimulatedScan", "ScannerModel",
    "SCANNERS", "STAIR_KINDS", "STAIR_TYPE_NAMES", "StairDesign", "sample_design",
    "RoughSettings", "rough_survey", "elevation_map", "foot_camera", "Mover", "GapBox",
]
