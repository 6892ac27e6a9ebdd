"""The handrail's height above the pitch line (the line of the nosings)."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ...types import Flight, Measured
from ..geometry import spread_uncertainty
from .flight import FlightFrame

#: a flight's railing needs this many points
MIN_RAIL_POINTS = 20
#: a flight shorter than this along the run gives no pitch line (metres)
MIN_PITCH_RUN = 0.1
#: railing points within this beyond the flight's sides are its own (metres)
RAIL_REACH = 0.3
#: a handrail stands this high above the pitch line (metres)
RAIL_HEIGHTS = (0.3, 1.5)
#: bin of the rail heights' histogram and its smoothing (metres, bins)
RAIL_BIN, RAIL_SMOOTH = 0.005, 1.5
#: a second peak this high (share of the first)...
RAIL_PARTNER_HEIGHT = 0.3
#: ...this far from it (metres) is the rail's other face
RAIL_PARTNER_GAP = (0.025, 0.08)
#: half a typical rail: the centre line under a top face seen alone (metres)
HALF_RAIL = 0.02
#: the handrail height's uncertainty at the least (metres)
MIN_RAIL_SIGMA = 0.005


def _rail_centre(h: np.ndarray) -> float:
    """The rail's centre line among the heights ``h``: the densest height
    (balusters spread evenly below it, the next flight's rail passes at other
    heights); a scanner sees its top face, and from below its bottom face too:
    the centre line is between the two, else half a typical rail under the top."""
    # (imported here: scipy.signal costs some 35 MB and 360 modules, and only a
    # railing seen over a flight needs it)
    from scipy.signal import find_peaks

    edges = np.arange(RAIL_HEIGHTS[0], RAIL_HEIGHTS[1] + RAIL_BIN, RAIL_BIN)
    dens = gaussian_filter1d(np.histogram(h, bins=edges)[0].astype(float), RAIL_SMOOTH)
    k = int(np.argmax(dens))
    peaks, _ = find_peaks(dens, height=RAIL_PARTNER_HEIGHT * dens[k])
    step = edges[1] - edges[0]
    partner = [p_ for p_ in peaks if RAIL_PARTNER_GAP[0] <= abs(p_ - k) * step <= RAIL_PARTNER_GAP[1]]
    if partner:
        other = max(partner, key=lambda p_: dens[p_])
        return 0.5 * (edges[k] + edges[other]) + 0.5 * step
    return edges[k] + 0.5 * step - HALF_RAIL


def _flight_rail(railing: np.ndarray, f: Flight, fr: FlightFrame) -> tuple[float, int] | None:
    """The handrail height over one flight and the railing points it stands on (None: not seen)."""
    if f.risers < 2 or fr.s1 - fr.s0 < MIN_PITCH_RUN:
        return None
    xy = railing[:, :2]
    s, t, z = xy @ fr.run.d, xy @ fr.run.n, railing[:, 2]
    sel = (s > fr.s0) & (s < fr.s1) & (np.abs(t - fr.run.t_mid) < fr.run.width / 2 + RAIL_REACH)
    if sel.sum() < MIN_RAIL_POINTS:
        return None
    lv = fr.levels
    # nosing of tread 1 at (s0, level 1); top nosing at (s1, top level)
    slope = (lv[-1] - lv[1]) / (fr.s1 - fr.s0)
    h = z[sel] - (lv[1] + (s[sel] - fr.s0) * slope)
    # a handrail stands 0.5-1.5 m above the pitch line; rails of the
    # storey above over the same plan are not this flight's
    plausible = (h > RAIL_HEIGHTS[0]) & (h < RAIL_HEIGHTS[1])
    h = h[plausible]
    if len(h) < MIN_RAIL_POINTS:
        return None
    return float(_rail_centre(h)), int(sel.sum())


def handrail_height(railing: np.ndarray, flights, frames) -> Measured | None:
    """Height of the handrail's top above the pitch line, over the flights where the railing (local frame) is seen."""
    if len(railing) < MIN_RAIL_POINTS:
        return None
    values = [v for v in (_flight_rail(railing, f, fr) for f, fr in zip(flights, frames, strict=True)) if v is not None]
    if not values:
        return None
    v = np.array([a for a, _ in values])
    return Measured(float(np.mean(v)), spread_uncertainty(v, floor=MIN_RAIL_SIGMA), int(sum(b for _, b in values)), float(np.std(v)))
