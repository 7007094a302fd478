# The 20 observatories of the paper's Table 1. Its "R.A./decl." columns are geodetic
# longitude/latitude (deg, east positive); "Altitude" is height above the ellipsoid (m).
# DRAO/CHIME and MWA/Murchison are near-duplicate rows kept as distinct sites, as in the paper.
defaults:
  n_telescopes: 2          # telescopes t1..tN per site unless a site lists its own
  telescope:
    fov_deg: 3.0
    filters: [g, r, i, z]
    slew_rate_deg_s: 2.0
    readout_s: 10.0
    settle_s: 5.0
sites:
  - {name: subaru, label: Subaru, lon_deg: -155.48, lat_deg: 19.83, height_m: 4139.00}
  - {name: tug, label: TUG, lon_deg: 30.34, lat_deg: 36.82, height_m: 2500.00}
  - {name: kagra, label: KAGRA, lon_deg: 137.31, lat_deg: 36.41, height_m: 414.18}
  - {name: alma, label: ALMA, lon_deg: -67.76, lat_deg: -23.03, height_m: 5000.00}
  - {name: mwa, label: MWA, lon_deg: 116.67, lat_deg: -26.70, height_m: 377.83}
  - {name: cerro_tololo, label: Cerro Tololo, lon_deg: -70.82, lat_deg: -30.17, height_m: 2215.00}
  - {name: virgo, label: VIRGO, lon_deg: 10.50, lat_deg: 43.63, height_m: 51.88}
  - {name: drao, label: DRAO, lon_deg: -119.62, lat_deg: 49.32, height_m: 546.57}
  - {name: g1, label: G1, lon_deg: 9.81, lat_deg: 52.25, height_m: 114.43}
  - {name: chime, label: CHIME, lon_deg: -119.62, lat_deg: 49.32, height_m: 555.37}
  - {name: sunspot, label: Sunspot, lon_deg: -105.82, lat_deg: 32.79, height_m: 2800.00}
  - {name: hale, label: Hale Telescope, lon_deg: -116.86, lat_deg: 33.36, height_m: 1706.00}
  - {name: lick, label: Lick Observatory, lon_deg: -121.64, lat_deg: 37.34, height_m: 1290.00}
  - {name: dct, label: Discovery Channel Telescope, lon_deg: -111.42, lat_deg: 34.74, height_m: 2337.00}
  - {name: murchison, label: Murchison Wide-field Array, lon_deg: 116.67, lat_deg: -26.70, height_m: 377.83}
  - {name: green_bank, label: Green Bank Telescope, lon_deg: -79.84, lat_deg: 38.43, height_m: 807.00}
  - {name: xinglong, label: Beijing Xing Long Observatory, lon_deg: 117.58, lat_deg: 40.39, height_m: 950.00}
  - {name: aao, label: Anglo-Australian Observatory, lon_deg: 149.07, lat_deg: -31.28, height_m: 1164.00}
  - {name: mcdonald, label: McDonald Observatory, lon_deg: -104.02, lat_deg: 30.67, height_m: 2075.00}
  - {name: paranal, label: Paranal Observatory, lon_deg: -70.40, lat_deg: -24.63, height_m: 2669.00}
# Site sets. n1..n20 are prefixes of one greedy farthest-point order on the sphere: start at
# subaru (row 0), then repeatedly add the site whose great-circle distance to the nearest
# chosen site is largest (ties: earliest row). That spreads each set in longitude and
# hemisphere; near-duplicates come last. Appendix B: north_heavy_10 = first 8 northern + first
# 2 southern sites of that order; south_heavy_10 = all 6 southern + first 4 northern.
sets:
  n1: [subaru]
  n2: [subaru, tug]
  n5: [subaru, tug, mwa, alma, xinglong]
  n10: [subaru, tug, mwa, alma, xinglong, green_bank, lick, aao, g1, mcdonald]
  n20: [subaru, tug, mwa, alma, xinglong, green_bank, lick, aao, g1, mcdonald,
        kagra, drao, virgo, cerro_tololo, dct, hale, paranal, sunspot, chime, murchison]
  north_heavy_10: [subaru, tug, xinglong, green_bank, lick, g1, mcdonald, kagra, mwa, alma]
  south_heavy_10: [mwa, alma, aao, cerro_tololo, paranal, murchison, subaru, tug, xinglong,
                   green_bank]
