"""Per-point geometric features (thesis section 3.2.1, Table 1, plus a few more).

``compute_features(cloud, radii=(0.1, 0.25, 0.5))`` returns a
:class:`~scan2ifc.types.FeatureTable` with one row per point. Every feature is
computed from coordinates only, in a local float32 frame anchored at the
cloud's minimum corner, so the values do not change when the scene is shifted
(survey offsets of 1e5 m) and, except ``normal_x`` and ``normal_y``, not when
it is rotated about z.

Neighbourhoods
--------------
Each scale ``r`` takes the neighbours within the radius ``r`` (or the ``k``
nearest). With ``voxels_per_radius = v`` (default 4) the neighbours at scale
``r`` are the centroids of voxels of side ``r / v`` (a scale pyramid, as in
Hackel et al. 2016), so a surface shows about ``pi v^2`` neighbours at every
scale and the features do not depend on how densely it was scanned; the
query points are the centroids of the finest voxels (``min(radii) / v``) and
every original point gets the features of its voxel. With ``coarse_radius``
the scales of at least that radius are described once per voxel of their own
pyramid level and copied to the representatives inside it (a 1 m scale changes
little over 25 cm, and costs far less that way).

Definitions
-----------
With ``lambda1 >= lambda2 >= lambda3 >= 0`` the eigenvalues of the
neighbourhood's covariance matrix (biased, 1/N) and
``e_i = lambda_i / (lambda1 + lambda2 + lambda3)``; ``v1`` the eigenvector of
``lambda1`` and ``n = (Nx, Ny, Nz)`` that of ``lambda3`` (the normal). We use
the eigenvalues themselves, not their square roots (pgeof's choice for
linearity, planarity and scattering), following Weinmann et al. 2015 and
Hackel et al. 2016 whom the thesis cites:

==================== ==============================================================
linearity            (lambda1 - lambda2) / lambda1
planarity            (lambda2 - lambda3) / lambda1
sphericity           lambda3 / lambda1
omnivariance         (e1 e2 e3)^(1/3)   (normalised eigenvalues: scale-free)
anisotropy           (lambda1 - lambda3) / lambda1   (= 1 - sphericity)
eigenentropy         -sum e_i ln e_i
surface_variation    e3 = lambda3 / (lambda1 + lambda2 + lambda3)
verticality          1 - |Nz|
normal_x/_y/_z       n oriented away from a reference point ("positive barycenter",
                     thesis Fig. 8): ceilings get Nz > 0, floors Nz < 0. The reference
                     is the middle of the free vertical space around the point: between
                     the nearest horizontal surfaces above and below it (``gap_above``,
                     ``gap_below``), clipped to its column's floor and ceiling
                     (``orient="space"``, default: right on every storey, where the
                     column's mid-height (``orient="column"``) falls near the slab
                     between two storeys and flips the upper floor and the lower
                     ceiling), the same but a surface with nothing scanned on one
                     side keeps its free space on the other (``orient="open"``: an
                     upper floor whose underside was never seen stays a floor), or
                     the cloud's barycenter (``orient="cloud"``, the
                     thesis). normal_x and
                     normal_y depend on the scene's azimuth and are not in the
                     default selection.
direction_z          |v1_z|: 1 for a vertical line (a baluster), 0 for a horizontal one
floor_flag           1 if no neighbour is more than ``flag_tolerance`` below the point
ceiling_flag         1 if no neighbour is more than ``flag_tolerance`` above the point
density              original points within r / (4/3 pi r^3), per m^3 (the
                     neighbours' point counts when they are voxel centroids).
                     Not in the default selection: it measures the scanner
                     (range, resolution, overlapping stations), not the geometry
plane_offset         |n . (c - p)| / r: distance of the point from the plane through
                     its neighbourhood's centroid c, in radii (a handrail in front of
                     a wall, a step's nosing)
centroid_offset      |c - p| / r: how far off-centre the point is in its neighbourhood
                     (0 inside a surface, about 0.4 at a plane's edge)
centroid_dz          (c_z - p_z) / r: signed height of the neighbourhood's centroid
                     above the point, in radii (a wall's foot sees the wall above it)
above_fraction       share of the neighbours more than ``flag_tolerance`` above /
below_fraction       below the point: the graded floor/ceiling flags (walls standing
                     on a floor, hanging below a ceiling), free of normal orientation
height_above_floor   z - (robust lowest z of the 3 x 3 xy columns around the point)
height_below_ceiling (robust highest z of those columns) - z
gap_above, gap_below distance to the nearest horizontal-surface point above / below
                     (beyond ``gap_tolerance``) in the 3 x 3 thin xy columns around
                     the point (``gap_column_size``), ``gap_cap`` where none. A
                     horizontal-surface point has verticality < 0.25 and
                     planarity > 0.3 at the smallest scale. Floors see the
                     ceiling far above and a thin slab below, ceilings the
                     reverse: this is what tells up- from down-facing surfaces
                     in multi-storey scans, where the barycenter cannot
vertical_run         on a vertical surface (smallest-scale verticality > 0.7): the
                     height of the unbroken stretch of vertical-surface points in
                     the point's 10 cm xy column (gaps up to 12 cm), 0 elsewhere; a
                     wall runs floor to ceiling, a slab edge, riser or cabinet
                     front stops short (:mod:`scan2ifc.features.context`)
vertical_run_wide    the same in 20 cm columns with gaps up to 20 cm (bridges a
                     sparse scan's rows)
floor_above,         share of the points within 0.5 m in plan and 0.4 m in height
floor_below,         that lie on horizontal surfaces facing up (floor-like) or
ceiling_above,       down (ceiling-like, by the oriented normal) in the layer
ceiling_below        0.03-0.4 m above / below the point: a slab's rim has its top
                     just above and its underside just below, a wall under a
                     ceiling the ceiling above, furniture its top above
==================== ==============================================================

Neighbourhoods with fewer than 3 points get 0 for the eigenvalue features and
the normal. Per-scale names carry the radius: ``planarity_r100mm``.
"""

from .compute import (  # noqa: F401
    ALL_FEATURES,
    COLUMN_FEATURES,
    DEFAULT_FEATURES,
    DEFAULT_RADII,
    SCALE_FEATURES,
    VoxelFeatures,
    Voxels,
    compute_features,
    compute_voxel_features,
    feature_names,
    scale_suffix,
    voxelize,
)

__all__ = [
    "compute_features",
    "compute_voxel_features",
    "feature_names",
    "voxelize",
    "Voxels",
    "VoxelFeatures",
    "ALL_FEATURES",
    "DEFAULT_FEATURES",
    "DEFAULT_RADII",
    "SCALE_FEATURES",
    "COLUMN_FEATURES",
    "scale_suffix",
]
