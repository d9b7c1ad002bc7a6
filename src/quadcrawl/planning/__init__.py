"""quadcrawl.planning."""
