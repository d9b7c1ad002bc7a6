"""quadcrawl.mathx."""
