"""The paper's published results, copied from its text (Zheng et al., Table 5 and
sections 3.1-3.3) for the side-by-side report. J/kg."""

from __future__ import annotations

#: Table 5: pair -> (average reward over the eight starts, maximum reward).
TABLE5: dict[str, tuple[float, float]] = {
    "tau+alpha": (3851, 6083), "tau+roll": (3523, 6187),
    "tau+beta": (3044, 6229), "tau+theta": (4075, 6687),
    "tau+V_a": (3833, 5979), "tau+V_h": (2427, 4687),
    "tau+p": (3973, 6666), "tau+V_w": (2270, 6625),
    "tau+q": (2104, 4145), "tau+a_w": (5403, 5979),
    "tau+r": (2221, 5125), "all": (6414, 6708),
}

#: Section 3.1 / Fig. 8: the missing cues that hurt most, most harmful first.
S1_MOST_HARMFUL = ("a_w", "p", "tau")
#: Section 3.2 / Fig. 10: the single live cues that guide soaring.
S2_EFFECTIVE = ("a_w", "tau")
#: Section 3.3.2 / Fig. 16: the best S4 combinations, best first.
S4_RANKING_TOP = ("tau+V_w", "tau+a_w", "tau")
#: Section 3.3.2 / Fig. 14: circling roll angle of the paper's agent, deg (its
#: frame; in ours, mirrored across x, the sign flips).
CIRCLING_ROLL_DEG = -48.0

#: A note on frames, repeated in the report (docs/conventions.md, Frames).
FRAME_NOTE = (
    "The paper does not give its ground frame's handedness. We read its x, y as "
    "north, east (NED). If it used x east, y north, z up, our frame is its mirror "
    "image across the x axis: its start (x, y) is our (x, -y) and its roll sign is "
    "flipped (its circling roll of about -48 deg appears as about +48 deg here). "
    "The eight evaluation starts are symmetric under that mirror; the training "
    "starts (-50, -50) and (50, -50) map to our (-50, 50) and (50, 50)."
)
