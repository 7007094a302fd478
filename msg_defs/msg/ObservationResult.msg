# What a telescope reports for one task; the ledger stores exactly this.
# Mirrors tasched_ros.core.model.ObservationRecord.

# Values of `outcome` (== tasched_ros.core.model.Outcome).
uint8 COMPLETED=0             # exposure taken
uint8 FAILED=1                # tried but failed (hardware, guiding, ...)
uint8 ABORTED=2               # started and stopped early (weather, cancel, new queue)
uint8 SKIPPED=3               # never started (window passed, not visible, closed)

std_msgs/Header header                    # stamp = when the result was reported
string task_id                            # ObservationTask.task_id
string block_id                           # ObservationTask.block_id
int64 field_id                            # SkyField.id of the observed field
string site                               # site name
string telescope                          # telescope name within the site
builtin_interfaces/Time start             # actual start of the exposure (UTC); planned start if skipped
builtin_interfaces/Time end               # actual end of the exposure (UTC); planned end if skipped
uint8 outcome                             # one of the constants above
float64 airmass                           # airmass at mid-exposure, NaN if unknown
float64 seeing_arcsec                     # delivered seeing FWHM, arcseconds, NaN if unknown
float64 sky_brightness_mag_arcsec2        # sky brightness in the filter, mag / arcsec^2, NaN if unknown
float64 limiting_mag_5sigma               # 5-sigma point-source limiting magnitude (m5), NaN if unknown
bool quality_ok                           # true if the data meet the survey's quality cuts
string reason                             # why it failed/aborted/skipped or why quality failed; empty if fine
