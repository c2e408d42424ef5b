"""Receiver ids in scenario.h5: generated or site ids, schema version 1 files, bad id columns."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.scenario_schema import generated_receiver_ids
from hapsmodel.results.summaries import format_scenario_summary, scenario_summary
from hapsmodel.scenario.receivers import load_sites_csv
from hapsmodel.scenario.scenario import Scenario

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"


def test_generated_ids_are_the_zero_padded_rows() -> None:
    assert generated_receiver_ids(3) == ("rx000000", "rx000001", "rx000002")
    assert generated_receiver_ids(1_000_001)[-1] == "rx1000000"
    assert len(set(generated_receiver_ids(12_345))) == 12_345


def test_the_shipped_demo_names_its_grid_receivers() -> None:
    demo = Scenario.load(DEMO_H5)
    assert demo.receiver_ids == generated_receiver_ids(demo.n_receivers)
    with h5py.File(DEMO_H5, "r") as h5:
        assert h5.attrs["schema_version"] == 2
        assert h5["/receivers/id"].shape == (demo.n_receivers,)


STRUCTURE_DATASETS = (
    "/city/structure_triangles_enu_m",
    "/city/triangle_structure",
    "/city/structure_names",
)


def _as_schema_v1(source: Path, target: Path) -> None:
    """A copy of ``source`` as hapsmodel wrote it with schema version 1: no /receivers/id."""
    target.write_bytes(source.read_bytes())
    with h5py.File(target, "r+") as h5:
        for path in ("/receivers/id", *STRUCTURE_DATASETS):
            del h5[path]
        h5.attrs["schema_version"] = np.int64(1)


def test_a_schema_v1_file_reads_with_generated_ids(tmp_path: Path) -> None:
    named = tmp_path / "named.h5"
    demo = Scenario.load(DEMO_H5)
    sites = tuple(f"渋谷-{i:03d}" for i in range(demo.n_receivers))  # UTF-8, not ASCII
    Scenario(**{**demo.__dict__, "receiver_ids": sites}).save(named)
    assert Scenario.load(named).receiver_ids == sites
    old = tmp_path / "v1.h5"
    _as_schema_v1(named, old)
    upgraded = Scenario.load(old)
    assert upgraded.receiver_ids == generated_receiver_ids(demo.n_receivers)
    np.testing.assert_array_equal(upgraded.skyline_el_deg, demo.skyline_el_deg)
    np.testing.assert_array_equal(upgraded.receivers_ecef_m, demo.receivers_ecef_m)
    resaved = tmp_path / "resaved.h5"
    upgraded.save(resaved)  # written as schema version 3, with the generated ids stored
    with h5py.File(resaved, "r") as h5:
        assert h5.attrs["schema_version"] == 3
        assert tuple(h5["/receivers/id"].asstr()[()]) == upgraded.receiver_ids


def test_writing_ids_of_the_wrong_length_is_refused(tmp_path: Path) -> None:
    demo = Scenario.load(DEMO_H5)
    short = Scenario(**{**demo.__dict__, "receiver_ids": ("a", "b")})
    with pytest.raises(InvalidInputError, match=r"/receivers/id has shape \(2,\)"):
        short.save(tmp_path / "short.h5")
    assert not (tmp_path / "short.h5").exists()


@pytest.mark.parametrize(
    ("ids", "message"),
    [
        (["A01", "A02", "A01"], r"line 4: site id 'A01' is already used on line 2; give every"),
        (["A01", " ", "A03"], r"line 3: column 'site_id' is empty; give every site an id"),
    ],
)
def test_a_sites_csv_with_bad_ids_is_refused(tmp_path: Path, ids: list[str], message: str) -> None:
    path = tmp_path / "sites.csv"
    rows = [f"{name},35.66,139.70" for name in ids]
    path.write_text("site_id,lat,lon\n" + "\n".join(rows) + "\n")
    with pytest.raises(DataFileError, match=message):
        load_sites_csv(path, "lat", "lon", "site_id")
    assert load_sites_csv(path, "lat", "lon").ids == ("0", "1", "2")  # no id column: row numbers


def test_site_ids_are_stripped(tmp_path: Path) -> None:
    path = tmp_path / "sites.csv"
    path.write_text("site_id,lat,lon\n A01 ,35.66,139.70\nA02,35.67,139.71\n")
    assert load_sites_csv(path, "lat", "lon", "site_id").ids == ("A01", "A02")


def test_info_names_the_first_and_last_receiver() -> None:
    summary = scenario_summary(Scenario.load(DEMO_H5))
    assert summary["receiver_ids"] == {"first": "rx000000", "last": "rx002396"}
    assert format_scenario_summary(summary).count("ids rx000000 to rx002396") == 1
