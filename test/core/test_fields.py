"""Field catalogs: shipped sets, their generator, refimpl formats and refusal of bad rows."""

import filecmp
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.fields import field_set, load_fields, load_refimpl_resources
from tasched_ros.core.inputs.paths import config_dir

REPO = Path(__file__).resolve().parents[2]
ZTF = Path("/work/shared/data/ztf")
REFIMPL = Path("/work/shared/data/refimpl")


def test_shipped_sets_are_nested_valid_and_reach_10000():
    previous = None
    for n in (50, 100, 200, 500, 1000, 5000, 10000):
        cat = field_set(n)
        assert len(cat) == n and len(np.unique(cat.ids)) == n
        assert ((cat.ra_deg >= 0) & (cat.ra_deg < 360)).all() and (abs(cat.dec_deg) <= 90).all()
        assert set(np.unique(cat.priority)) <= {1.0, 2.0, 3.0}
        if previous is not None:
            np.testing.assert_array_equal(cat.ids[: len(previous)], previous.ids)
            np.testing.assert_array_equal(cat.priority[: len(previous)], previous.priority)
        previous = cat
    assert (previous.dec_deg < -80).any() and (previous.dec_deg > 80).any()


def test_band_sets_stay_in_their_declination_bands():
    bands = {"low": lambda d: abs(d) <= 30, "mid": lambda d: (abs(d) >= 30) & (abs(d) <= 60),
             "high": lambda d: d <= -60}
    for name, inside in bands.items():
        cat = load_fields(config_dir() / "fields" / f"fields_{name}_1000.csv")
        assert len(cat) == 1000 and inside(cat.dec_deg).all()


@pytest.mark.skipif(not ZTF.is_dir(), reason="needs the ZTF grid files")
def test_generator_reproduces_shipped_files_byte_for_byte(tmp_path):
    subprocess.run([sys.executable, str(REPO / "scripts" / "make_field_sets.py"),
                    "--ztf-dir", str(ZTF), "--out", str(tmp_path)], check=True)
    shipped = sorted(p.name for p in (config_dir() / "fields").glob("*.csv"))
    assert shipped == sorted(p.name for p in tmp_path.glob("*.csv"))
    match, mismatch, errors = filecmp.cmpfiles(config_dir() / "fields", tmp_path, shipped,
                                               shallow=False)
    assert (mismatch, errors) == ([], [])


def write(tmp_path, text, name="fields.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_csv_columns_in_any_order(tmp_path):
    cat = load_fields(write(tmp_path, "priority,dec_deg,ra_deg,id\n2,-10.5,359.9,7\n0,88,0,8\n"))
    assert cat.ids.tolist() == [7, 8] and cat.ra_deg.tolist() == [359.9, 0.0]
    assert cat.dec_deg.tolist() == [-10.5, 88.0] and cat.priority.tolist() == [2.0, 0.0]


def test_refimpl_surveyplan_format(tmp_path):
    path = write(tmp_path, "obs_id      RA         DEC  filter user_prior obs_time total_time\n"
                 "001101   202.65952   -6.25000   0   1   0   1.97\n"
                 "001102   209.59920   -6.25000   0   2   0   0.28\n", "surveyplan")
    cat = load_fields(path)
    assert cat.ids.tolist() == [1101, 1102] and cat.priority.tolist() == [1.0, 2.0]
    if (REFIMPL / "surveyplan-50").is_file():
        assert len(load_fields(REFIMPL / "surveyplan-50")) == 50


def test_refimpl_resources_become_one_telescope_sites(tmp_path):
    path = write(tmp_path, " res_id  res_name  RA  DEC  elevation\n"
                 " 1  mcdonald  -104.02166669  30.67166669  2075\n"
                 " 2  kagra  137.30595601  36.41186034  414.18\n", "resources")
    sites = load_refimpl_resources(path)
    assert [(s.name, s.lon_deg, s.lat_deg, s.n_telescopes) for s in sites] == [
        ("mcdonald", -104.02166669, 30.67166669, 1), ("kagra", 137.30595601, 36.41186034, 1)]
    bad = write(tmp_path, " res_id res_name RA DEC elevation\n 1 x 10 95 0\n", "bad")
    with pytest.raises(InputError, match="95"):
        load_refimpl_resources(bad)


@pytest.mark.parametrize("body, needle", [
    ("1,10,20,1\n1,11,21,1\n", "duplicate field id 1"),
    ("1,nan,20,1\n", "nan"),
    ("1,10,inf,1\n", "inf"),
    ("1,360,20,1\n", "360"),
    ("1,-0.5,20,1\n", "-0.5"),
    ("1,10,-91,1\n", "-91"),
    ("1,10,20,-1\n", "-1"),
    ("1,10,2O,1\n", "2O"),
    ("1.5,10,20,1\n", "1.5"),
    ("1,10,20\n", "expected 4 columns"),
])
def test_bad_rows_name_file_row_and_value(tmp_path, body, needle):
    path = write(tmp_path, "id,ra_deg,dec_deg,priority\n5,1,2,3\n" + body)
    with pytest.raises(InputError) as err:
        load_fields(path)
    assert err.value.source == str(path) and err.value.row >= 3
    assert needle in str(err.value)


@pytest.mark.parametrize("header, needle", [
    ("id,ra_deg,dec_deg,priority,mag", "unknown column 'mag'"),
    ("id,ra_deg,dec_deg", "missing column 'priority'"),
    ("obs_id RA DEC filter user_prior", "missing column 'obs_time'"),
])
def test_bad_headers(tmp_path, header, needle):
    with pytest.raises(InputError, match=needle):
        load_fields(write(tmp_path, header + "\n"))


def test_unknown_shipped_size():
    with pytest.raises(InputError, match="fields_50"):
        field_set(7)
