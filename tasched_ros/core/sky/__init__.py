"""The sky seen from each site.

Time scales and frames, sun and moon, visibility masks, photometry.
"""
