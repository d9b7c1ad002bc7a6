"""placeholder"""

from quadcrawl.experiments import Experiment, ExperimentResult

EXPERIMENT = Experiment("perception-quality", "placeholder", lambda out: ExperimentResult("perception-quality", {}, {}))
