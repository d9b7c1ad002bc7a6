"""quadcrawl.robot."""
