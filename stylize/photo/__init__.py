"""Photograph handling for stylisation: analysis of photos into spot-noise control maps."""
