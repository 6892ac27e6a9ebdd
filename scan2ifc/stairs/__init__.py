"""Measuring staircases: levelling, instances, measured parameters (designing one from the
measurement, the templates and their fit, is :mod:`scan2ifc.design`).

>>> from scan2ifc.stairs import level_cloud, find_stair_instances, extract_stairs
>>> cloud, R = level_cloud(cloud)                       # doctest: +SKIP
>>> stairs = extract_stairs(cloud, cloud.labels)        # doctest: +SKIP
>>> stairs[0].flights[0].riser_heights                  # doctest: +SKIP
"""

from .extract import extract_stair, extract_stairs, write_stair_parameters  # noqa: F401
from .instances import find_stair_instances, k_distance_eps  # noqa: F401
from .level import estimate_up, level_cloud  # noqa: F401
from .stair_type import classify_stair, ifc_stair_type  # noqa: F401
