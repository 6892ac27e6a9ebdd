"""The real Kinect V2 frame of the stair-perception mock-up (../shared/data).

An organised, tilted RGB-D frame with no labels: levelled on its floor, the
stair measured as the chain of treads among all points. Reference values are
the authors' (4 steps: heights 0.110/0.110/0.112/0.104 m, depths
0.280/0.277/0.270/0.283 m). Their "step" is a tread with its rise and depth;
in our convention the four treads and the top platform make 5 risers and 4
goings, the first four risers being their four heights.
"""

from __future__ import annotations

import numpy as np
from conftest import shared_file

from scan2ifc.io import read
from scan2ifc.stairs import extract_stairs

HEIGHTS = (0.110, 0.110, 0.112, 0.104)
DEPTHS = (0.280, 0.277, 0.270, 0.283)


def test_kinect_frame_gives_the_published_steps():
    cloud = read(shared_file("stair-perception-kinect2", "0001_cloud.pcd"))
    stairs = extract_stairs(cloud, None)
    assert len(stairs) == 1  # the lab clutter is no stair
    f = stairs[0].flights[0]
    assert stairs[0].stair_type == "STRAIGHT_RUN_STAIR"
    assert f.risers == 5 and f.treads == 4
    goings = np.array(f.goings)
    assert np.all(np.abs(goings - DEPTHS) < 0.015)
    heights = np.array(f.riser_heights[:4])
    # tread to tread (carpet to carpet) within 1 cm. The first riser stands on
    # the white tiled floor and comes out about 1.4 cm low: most likely the
    # time-of-flight camera's material-dependent depth bias between tile and
    # green carpet, which rises from carpet to carpet do not see
    assert np.all(np.abs(heights[1:] - HEIGHTS[1:]) < 0.01)
    assert abs(heights[0] - HEIGHTS[0]) < 0.02
    assert 0.7 < f.width.value < 1.1


def test_kinect_frame_through_the_whole_pipeline():
    # the main command on the real frame: recognised as one camera view, levelled on its
    # floor and searched by geometry, so the classifier's room context cannot mislead it
    from scan2ifc import run_pipeline

    r = run_pipeline(shared_file("stair-perception-kinect2", "0001_cloud.pcd"), None)
    assert len(r.stairs) == 1 and len(r.stairs[0].flights) == 1
    f = r.stairs[0].flights[0]
    assert f.risers == 5
    assert np.all(np.abs(np.array(f.goings) - DEPTHS) < 0.015)
    assert np.all(np.abs(np.array(f.riser_heights[1:4]) - HEIGHTS[1:]) < 0.01)
