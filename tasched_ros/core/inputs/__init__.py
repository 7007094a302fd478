"""What a run is given: sites, fields, typed settings and plan files, validated on load."""
