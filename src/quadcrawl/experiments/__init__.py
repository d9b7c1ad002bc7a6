"""quadcrawl.experiments."""
