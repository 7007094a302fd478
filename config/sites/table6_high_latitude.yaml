# Appendix C of the reference paper (Table 6): "five sites that can observe high-latitude
# fields", each location used twice "to keep the total number of sites consistent" (10).
# The paper does not name them. High-latitude fields lie at dec -90..-60, which only a southern
# site lifts above 30 deg; Table 1 has six southern rows, of which MWA and Murchison are the same
# place, so the five distinct southern locations are taken: ALMA, MWA, Cerro Tololo, AAO and
# Paranal (coordinates as in table1.yaml), each as two sites (<name>_a, <name>_b).
defaults:
  n_telescopes: 2
  telescope:
    fov_deg: 3.0
    filters: [g, r, i, z]
    slew_rate_deg_s: 2.0
    readout_s: 10.0
    settle_s: 5.0
sites:
  - {name: alma_a, label: ALMA (a), lon_deg: -67.76, lat_deg: -23.03, height_m: 5000.00}
  - {name: alma_b, label: ALMA (b), lon_deg: -67.76, lat_deg: -23.03, height_m: 5000.00}
  - {name: mwa_a, label: MWA (a), lon_deg: 116.67, lat_deg: -26.70, height_m: 377.83}
  - {name: mwa_b, label: MWA (b), lon_deg: 116.67, lat_deg: -26.70, height_m: 377.83}
  - {name: cerro_tololo_a, label: Cerro Tololo (a), lon_deg: -70.82, lat_deg: -30.17, height_m: 2215.00}
  - {name: cerro_tololo_b, label: Cerro Tololo (b), lon_deg: -70.82, lat_deg: -30.17, height_m: 2215.00}
  - {name: aao_a, label: Anglo-Australian Observatory (a), lon_deg: 149.07, lat_deg: -31.28, height_m: 1164.00}
  - {name: aao_b, label: Anglo-Australian Observatory (b), lon_deg: 149.07, lat_deg: -31.28, height_m: 1164.00}
  - {name: paranal_a, label: Paranal Observatory (a), lon_deg: -70.40, lat_deg: -24.63, height_m: 2669.00}
  - {name: paranal_b, label: Paranal Observatory (b), lon_deg: -70.40, lat_deg: -24.63, height_m: 2669.00}
sets:
  high_latitude_5x2: [alma_a, alma_b, mwa_a, mwa_b, cerro_tololo_a, cerro_tololo_b, aao_a,
                      aao_b, paranal_a, paranal_b]
