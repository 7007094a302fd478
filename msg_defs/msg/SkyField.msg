# A survey field: one pointing on the sky, ICRS coordinates.
# Mirrors one row of tasched_ros.core.model.FieldCatalog.

int64 id            # catalogue field id, unique within the survey's field catalogue
float64 ra_deg      # right ascension (ICRS), degrees, [0, 360)
float64 dec_deg     # declination (ICRS), degrees, [-90, 90]
float64 priority    # scientific priority weight of the field, >= 0 (larger = more wanted)
