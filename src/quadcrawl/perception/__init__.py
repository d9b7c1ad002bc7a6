"""quadcrawl.perception: the height map the planner reads (IV-B, IV-C), its degradation model and its quality.

Pure numpy: this package never imports the simulator (sim/) nor the interface; the simulator's scanner fills a
:class:`HeightMap` and the controller hands it to the planner.
"""

from quadcrawl.perception.degradation import DegradationParams, MapDegradation, MapDelay
from quadcrawl.perception.heightmap import HeightMap, grid_origin

__all__ = ["DegradationParams", "HeightMap", "MapDegradation", "MapDelay", "grid_origin"]
