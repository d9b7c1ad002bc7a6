"""quadcrawl.perception: the height map the planner reads (IV-B, IV-C), its degradation model and its quality.

Pure numpy: this package never imports the simulator (sim/) nor the interface (which sits above it and carries
a :class:`HeightMap` in ``Sensors.height_map``); the simulator's scanner fills a map, the controller hands it
to the planner as a ``MapView`` (or not: blind), as the mode and the map's measured quality say.
"""

from quadcrawl.perception.degradation import DegradationParams, MapDegradation, MapDelay
from quadcrawl.perception.heightmap import HeightMap, grid_origin
from quadcrawl.perception.quality import MAP_LAYERS, MapQuality

__all__ = ["MAP_LAYERS", "DegradationParams", "HeightMap", "MapDegradation", "MapDelay", "MapQuality", "grid_origin"]
