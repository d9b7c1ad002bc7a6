"""Reactive behaviours of Section V: step reflex, height reflex, slip detection."""
