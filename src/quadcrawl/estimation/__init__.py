"""quadcrawl.estimation."""
