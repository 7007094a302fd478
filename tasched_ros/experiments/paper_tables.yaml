# The reference paper's published results, transcribed by hand from
# /work/shared/reference/multilevel-scheduling-paper.txt (section 5 and appendices A-C).
# Units as printed: UCOT and UC in minutes, TAR in percent, airmass and m5 as [median, std].
# Every table names the paper's table (and the line of the text file it starts near).

table2:
  # Table 2, "Summary of Results of All Data Sets After the Duration of 1-10 Long-term
  # Scheduling Processes" (text line ~282). Key: "<sites>x<fields>", one value per day 1..10.
  source: "Table 2 (section 5.2)"
  rows:
    1x50:
      UNO: [3.82, 4.68, 6.56, 5.01, 4.72, 7.06, 7.48, 7.14, 6.77, 6.53]
      UCOT: [19.12, 23.39, 32.82, 25.04, 23.58, 35.28, 37.42, 35.71, 33.85, 32.65]
      UC: [139.25, 128.03, 114.82, 103.88, 107.28, 100.16, 94.46, 92.95, 91.77, 92.18]
      TAR: [93.60, 64.95, 58.63, 57.08, 49.74, 50.60, 51.08, 47.75, 44.81, 42.38]
    2x50:
      UNO: [5.23, 4.79, 4.45, 4.19, 9.63, 11.90, 14.40, 17.94, 17.58, 16.94]
      UCOT: [25.17, 23.93, 22.25, 20.93, 48.14, 59.51, 71.99, 89.71, 87.89, 84.71]
      UC: [101.20, 98.16, 95.72, 94.65, 85.37, 79.90, 75.65, 70.92, 70.76, 70.31]
      TAR: [94.56, 67.26, 53.49, 49.09, 50.50, 49.00, 47.33, 47.97, 45.68, 44.39]
    5x100:
      UNO: [4.46, 11.15, 12.62, 14.25, 16.77, 17.72, 19.40, 18.79, 18.25, 19.72]
      UCOT: [22.32, 55.76, 63.11, 71.24, 83.86, 88.59, 97.02, 93.93, 91.24, 98.62]
      UC: [156.31, 131.84, 115.14, 102.88, 95.94, 89.77, 86.48, 86.06, 85.85, 82.37]
      TAR: [92.74, 79.07, 73.66, 71.32, 67.64, 66.04, 61.50, 59.37, 57.57, 56.55]
    10x200:
      UNO: [2.46, 3.73, 4.94, 6.04, 7.72, 9.22, 9.92, 12.39, 12.61, 13.15]
      UCOT: [12.28, 18.63, 24.69, 30.19, 38.60, 46.10, 49.61, 61.94, 63.04, 65.73]
      UC: [199.64, 170.99, 150.30, 137.31, 126.59, 119.04, 112.97, 107.99, 103.51, 99.57]
      TAR: [96.12, 91.37, 89.54, 87.57, 85.58, 83.93, 82.36, 79.88, 78.93, 77.41]
    20x500:
      UNO: [1.28, 1.87, 2.39, 3.22, 3.11, 3.95, 3.84, 5.15, 4.94, 4.85]
      UCOT: [6.38, 9.36, 11.95, 16.11, 15.56, 19.73, 19.21, 25.73, 24.72, 24.24]
      UC: [194.43, 168.77, 148.27, 131.42, 122.81, 109.15, 101.88, 91.68, 82.85, 76.48]
      TAR: [95.98, 95.21, 94.51, 91.98, 90.69, 89.41, 88.51, 87.14, 86.59, 86.65]
    20x1000:
      UNO: [0.85, 1.08, 1.35, 1.52, 1.71, 1.95, 2.59, 2.59, 3.09, 2.98]
      UCOT: [4.27, 5.41, 6.76, 7.60, 8.56, 9.75, 12.97, 12.96, 15.45, 14.90]
      UC: [187.32, 178.41, 172.35, 164.30, 150.46, 136.19, 120.91, 108.49, 99.65, 87.68]
      TAR: [98.22, 98.19, 97.83, 96.92, 95.93, 94.85, 94.44, 94.31, 92.96, 93.18]

table3:
  # Table 3, altitude limits after 10 long-term scheduling processes, 10 sites x 200 fields
  # (text line ~359; the set-up is section 5.4 and figure 9).
  source: "Table 3 (section 5.4)"
  columns:
    alt0: {Airmass: [1.37, 0.32], m5: [23.54, 0.30], UNO: 2.65, UCOT: 13.25, UC: 37.56, TAR: 93.50}
    alt30: {Airmass: [1.30, 0.25], m5: [23.59, 0.27], UNO: 2.01, UCOT: 10.03, UC: 30.53, TAR: 92.89}
    alt60: {Airmass: [1.07, 0.04], m5: [23.78, 0.17], UNO: 2.48, UCOT: 12.41, UC: 27.89, TAR: 84.44}

table4:
  # Table 4 (appendix A, text line ~418): one month, three lunar scenarios. Scen1: moon
  # illumination < 5 %; Scen2: moon up, 5-50 %; Scen3: moon up, > 50 %.
  source: "Table 4 (appendix A)"
  columns:
    scen1: {Airmass: [1.44, 0.32], m5: [22.84, 0.58], UNO: 3.13, UCOT: 15.67, UC: 215.72, TAR: 90.97}
    scen2: {Airmass: [1.47, 0.31], m5: [22.90, 0.60], UNO: 4.68, UCOT: 23.39, UC: 168.68, TAR: 76.30}
    scen3: {Airmass: [1.46, 0.31], m5: [22.81, 0.49], UNO: 8.25, UCOT: 41.28, UC: 158.82, TAR: 68.30}

table5:
  # Table 5 (appendix B, text line ~449): Scen4 = more sites in the north, Scen5 = more in the
  # south, 10 long-term scheduling processes.
  source: "Table 5 (appendix B)"
  columns:
    north: {Airmass: [1.53, 0.37], m5: [22.64, 0.51], UNO: 8.29, UCOT: 41.46, UC: 72.40, TAR: 69.18}
    south: {Airmass: [1.49, 0.37], m5: [22.73, 0.52], UNO: 9.26, UCOT: 46.31, UC: 32.48, TAR: 80.71}

table6:
  # Table 6 (appendix C, text line ~480): fields at low |dec| < 30, middle 30-60 and high
  # latitudes (dec < -60), five sites able to see high-latitude fields, each doubled. The
  # table's columns are "Scen6, 7, 8" while the text calls them scenarios 7, 8, 9; in the
  # order low, middle, high.
  source: "Table 6 (appendix C)"
  columns:
    low: {Airmass: [1.53, 0.37], m5: [22.76, 0.57], UNO: 5.33, UCOT: 26.67, UC: 151.73, TAR: 74.71}
    mid: {Airmass: [1.45, 0.39], m5: [22.79, 0.58], UNO: 6.30, UCOT: 31.51, UC: 175.86, TAR: 65.71}
    high: {Airmass: [4.10, 1.36], m5: [21.78, 0.48], UNO: 10.66, UCOT: 53.29, UC: 42.42, TAR: 63.89}

year:
  # Figure 7 (section 5.2): 5 sites x 100 fields over one year, sampled once a week. The
  # paper prints no numbers, only that "the uniformity is also relatively stable".
  source: "Figure 7 (section 5.2): no published numbers"

timing:
  # Section 5.3 and figure 8 (text lines ~323-337). Figure 8's bars carry no printed values;
  # the text gives only these statements (Gurobi on four 2.2 GHz Xeon cores, 32 GB).
  source: "Section 5.3 / figure 8 (text only; the figure's values are not printed)"
  statements:
    - "20 sites x 1000 fields: preprocessing is about 60 % of the total time"
    - "global scheduling takes about 40-55 % of the total execution time"
    - "decision time for 1000 fields is less than 1 h (10 sites) and 2 h (20 sites)"
    - "preprocessing and scheduling time grow quasi-linearly with the data volume"
  bounds_s:
    10x1000: 3600
    20x1000: 7200
  preprocessing_share:
    20x1000: 0.60
