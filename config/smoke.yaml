# Parameters of the smoke demo (`make night` until the night simulation exists).
# `/**/node:` matches the node in any namespace (a bare `node:` key does not).
/**/tasched_echo:
  ros__parameters:
    depth: 20
    airmass: 1.25
    seeing_arcsec: 0.9
    phase_s: 0.05
    label: "smoke demo"
