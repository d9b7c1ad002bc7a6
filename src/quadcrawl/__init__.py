"""quadcrawl: the rough-terrain crawl of Focchi et al. on HyQ, in MuJoCo, with a Pinocchio-based controller."""

from quadcrawl.errors import ConfigError, QuadcrawlError, ScenarioError, UnsupportedFeatureError

__all__ = ["ConfigError", "QuadcrawlError", "ScenarioError", "UnsupportedFeatureError", "__version__"]
__version__ = "0.1.0"
