"""Site tables: the shipped Table 1, its documented sets, and refusal of bad rows."""

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.paths import config_dir
from tasched_ros.core.inputs.sites import NAME, load_sites, site_set

TABLE = config_dir() / "sites" / "table1.yaml"


def farthest_point_order(sites):
    """The documented rule: start at row 0, add the site farthest from the chosen ones."""
    lon, lat = (np.radians([getattr(s, k) for s in sites]) for k in ("lon_deg", "lat_deg"))
    v = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], 1)
    order, dist = [0], np.arccos(np.clip(v @ v[0], -1, 1))
    while len(order) < len(sites):
        d = dist.copy()
        d[order] = -1
        order.append(int(np.argmax(d)))
        dist = np.minimum(dist, np.arccos(np.clip(v @ v[order[-1]], -1, 1)))
    return [sites[i].name for i in order]


def test_shipped_table_has_twenty_distinct_sites_with_two_telescopes():
    sites = load_sites(TABLE)
    assert len(sites) == 20 and len({s.name for s in sites}) == 20
    assert all(NAME.match(s.name) for s in sites)
    assert all([t.name for t in s.telescopes] == ["t1", "t2"] for s in sites)
    by_name = {s.name: s for s in sites}
    assert (by_name["subaru"].lon_deg, by_name["subaru"].lat_deg) == (-155.48, 19.83)
    assert by_name["drao"].height_m != by_name["chime"].height_m


def test_sets_are_prefixes_of_the_farthest_point_order():
    order = farthest_point_order(load_sites(TABLE))
    for n in (1, 2, 5, 10, 20):
        assert [s.name for s in site_set(n)] == order[:n]
    north = [n for n in order if next(s for s in site_set(20) if s.name == n).lat_deg > 0]
    south = [n for n in order if n not in north]
    assert [s.name for s in load_sites(TABLE, set_name="north_heavy_10")] == north[:8] + south[:2]
    assert [s.name for s in load_sites(TABLE, set_name="south_heavy_10")] == south + north[:4]


def test_unknown_set_is_refused():
    with pytest.raises(InputError, match="n3"):
        site_set(3)


def write(tmp_path, text):
    path = tmp_path / "sites.yaml"
    path.write_text(text)
    return path


GOOD = "{name: a1, lon_deg: 10.0, lat_deg: 20.0, height_m: 100.0}"


def test_defaults_and_per_site_override(tmp_path):
    path = write(tmp_path, f"""
defaults: {{n_telescopes: 3, telescope: {{fov_deg: 5.0, slew_rate_deg_s: 1.5}}}}
sites:
  - {GOOD}
  - {{name: b2, lon_deg: 359.5, lat_deg: -90, height_m: -10,
      telescopes: [{{name: big, fov_deg: 1.0}}, {{}}]}}
""")
    a, b = load_sites(path)
    assert [t.name for t in a.telescopes] == ["t1", "t2", "t3"]
    assert all(t.fov_deg == 5.0 and t.slew_rate_deg_s == 1.5 for t in a.telescopes)
    assert [(t.name, t.fov_deg, t.slew_rate_deg_s) for t in b.telescopes] == [
        ("big", 1.0, 1.5), ("t2", 5.0, 1.5)]


@pytest.mark.parametrize("row, needle", [
    ("{name: a2, lon_deg: 10, lat_deg: 95, height_m: 0}", "95"),
    ("{name: a2, lon_deg: 360, lat_deg: 0, height_m: 0}", "360"),
    ("{name: a2, lon_deg: -181, lat_deg: 0, height_m: 0}", "-181"),
    ("{name: a2, lon_deg: 0, lat_deg: 0, height_m: 9500}", "9500"),
    ("{name: a1, lon_deg: 0, lat_deg: 0, height_m: 0}", "duplicate site name 'a1'"),
    ("{name: Bad-Name, lon_deg: 0, lat_deg: 0, height_m: 0}", "Bad-Name"),
    ("{name: a2, lon_deg: 0, lat_deg: 0, height_m: 0, colour: red}", "colour"),
    ("{name: a2, lon_deg: 0, lat_deg: 0}", "height_m"),
    ("{name: a2, lon_deg: 0, lat_deg: 0, height_m: 0, telescopes: []}", "at least one"),
    ("{name: a2, lon_deg: 0, lat_deg: 0, height_m: 0, telescopes: [{slew_rate_deg_s: 0}]}",
     "slew_rate_deg_s: 0"),
    ("{name: a2, lon_deg: x, lat_deg: 0, height_m: 0}", "'x'"),
])
def test_bad_rows_name_file_row_and_value(tmp_path, row, needle):
    path = write(tmp_path, f"sites:\n  - {GOOD}\n  - {row}\n")
    with pytest.raises(InputError) as err:
        load_sites(path)
    message = str(err.value)
    assert str(path) in message and needle in message and "1" in message.split(needle)[0]


def test_bad_sets_and_top_level_keys(tmp_path):
    with pytest.raises(InputError, match="unknown site 'zz'"):
        load_sites(write(tmp_path, f"sites: [{GOOD}]\nsets: {{s: [a1, zz]}}\n"), set_name="s")
    with pytest.raises(InputError, match="stations"):
        load_sites(write(tmp_path, f"sites: [{GOOD}]\nstations: 1\n"))
    with pytest.raises(InputError, match="non-empty 'sites'"):
        load_sites(write(tmp_path, "sites: []\n"))
