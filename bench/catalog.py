"""The benchmarks' methods and worlds, by name: what ``alignav bench`` offers without importing a benchmark."""

NAV_METHODS = ("geometric", "rca", "supervised", "sterling")
NAV_WORLDS = ("trail_narrow", "marble_detour", "grass_bush", "equal_bricks", "sidewalk_straight", "sidewalk_lawn")
PATERN_METHODS = ("geometric", "rca", "supervised", "patern_minus", "patern_plus")
PATERN_WORLDS = ("patern_known", "patern_pebble", "patern_bush", "patern_pebble_night", "patern_bush_night")
REPRESENTATION_METHODS = ("sterling", "vi_only", "mm_only", "autoencoder", "pixels")
