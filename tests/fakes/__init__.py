"""Fake drivers for tests, registered like real ones; shipped code never imports them."""
