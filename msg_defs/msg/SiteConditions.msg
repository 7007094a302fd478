# Weather and enclosure state of one site, from the weather station (or the simulator).

std_msgs/Header header                    # stamp = time of the measurement
string site                               # site name
bool dome_open                            # true if the enclosures may be open (observing allowed)
float64 cloud_fraction                    # fraction of the sky covered by clouds, [0, 1]
float64 seeing_arcsec                     # seeing FWHM at zenith, arcseconds
float64 wind_speed_m_s                    # wind speed, metres per second
float64 humidity_percent                  # relative humidity, percent, [0, 100]
