"""RGB colours of the scene's materials and of the background surfaces."""
from __future__ import annotations

# RGB colours (0-255) of the scene's materials, before illumination.
COLOURS: dict[str, tuple[float, float, float]] = {
    "brown": (192.0, 146.0, 92.0),      # tan brown (dehulled) rice
    "white": (222.0, 221.0, 206.0),     # milled white rice
    "background": (17.0, 16.0, 20.0),   # dark board / black cloth
    "paper": (244.0, 244.0, 238.0),     # white paper reference
    "coin": (150.0, 150.0, 146.0),      # greyish metallic reference disc
    "distractor_coin": (88.0, 94.0, 82.0),
    "cap": (186.0, 62.0, 34.0),         # red bottle cap
    "label": (232.0, 224.0, 190.0),     # cream label
    "dust": (238.0, 236.0, 230.0),
}


# Background surfaces (RGB): the seed's dark surface, the black cloth and the
# blue paper of the real photos in ../shared/real_photos/.
BACKGROUNDS: dict[str, tuple[float, float, float]] = {
    "dark": COLOURS["background"],
    "black_cloth": (5.0, 5.0, 7.0),
    "blue_paper": (58.0, 77.0, 180.0),
}


