"""Scenarios read from files: GeoJSON regions and the built-in GBR and demo scenarios (:mod:`.geojson`), and
the Chao et al. team orienteering benchmark instances (:mod:`.top`)."""
