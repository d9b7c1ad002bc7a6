"""quadcrawl.sim."""
