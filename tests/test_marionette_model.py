"""The marionette SDF loads into a MultibodyPlant, passes the structure checks, and bad files are refused by name."""

from pathlib import Path

import numpy as np
import pytest

from workbench.errors import ModelError
from workbench.marionette.model import DEFAULT_MARIONETTE_SDF, load_marionette_parameters, load_marionette_plant

SDF_TEXT = DEFAULT_MARIONETTE_SDF.read_text()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "puppet.sdf"
    path.write_text(text)
    return path


def test_project_sdf_is_a_continuous_plant_with_eleven_dofs_and_documented_parameters():
    plant, _ = load_marionette_plant()
    assert plant.time_step() == 0.0
    assert plant.num_positions() == 11 and plant.num_velocities() == 11
    par = load_marionette_parameters(plant=plant)
    assert par.masses.shape == (10,) and np.all(par.masses > 0)
    assert par.rods.shape == (9, 2)
    assert par.rest_lengths.shape == (4,)
    assert par.k1 > 0 and par.k2 > 0 and par.mu > 0 and par.gravity == pytest.approx(9.81)
    # q = 0 puts the pelvis at the origin and the figure 0.52 m tall (head 0.24 above, feet 0.28 below)
    assert np.sort(par.drake_q_index).tolist() == list(range(11))


def test_missing_file_is_named(tmp_path):
    missing = tmp_path / "nope.sdf"
    with pytest.raises(ModelError, match="nope.sdf"):
        load_marionette_parameters(missing)


def test_malformed_xml_is_named(tmp_path):
    path = _write(tmp_path, SDF_TEXT[: len(SDF_TEXT) // 2])
    with pytest.raises(ModelError, match="puppet.sdf"):
        load_marionette_parameters(path)


def test_rotational_inertia_is_refused_as_not_a_point_mass(tmp_path):
    zero = "<mass>0.1</mass>\n        <inertia><ixx>0</ixx><ixy>0</ixy><ixz>0</ixz><iyy>0</iyy><iyz>0</iyz><izz>0</izz>"
    assert zero in SDF_TEXT  # the head rod
    text = SDF_TEXT.replace(
        zero,
        zero.replace("<ixx>0</ixx>", "<ixx>1e-3</ixx>")
        .replace("<iyy>0</iyy>", "<iyy>1e-3</iyy>")
        .replace("<izz>0</izz>", "<izz>1e-3</izz>"),
    )
    with pytest.raises(ModelError, match="puppet.sdf.*rotational inertia"):
        load_marionette_parameters(_write(tmp_path, text))


def test_out_of_plane_joint_axis_is_refused(tmp_path):
    text = SDF_TEXT.replace('<xyz expressed_in="__model__">0 1 0</xyz>', '<xyz expressed_in="__model__">1 0 0</xyz>', 1)
    with pytest.raises(ModelError, match="puppet.sdf.*world \\+y"):
        load_marionette_parameters(_write(tmp_path, text))


def test_missing_string_attachment_is_refused(tmp_path):
    start = SDF_TEXT.index('<frame name="string_m7_p3"')
    end = SDF_TEXT.index("</frame>", start) + len("</frame>")
    with pytest.raises(ModelError, match="puppet.sdf.*string_m7_p3"):
        load_marionette_parameters(_write(tmp_path, SDF_TEXT[:start] + SDF_TEXT[end:]))


def test_unequal_string_constants_are_refused(tmp_path):
    text = SDF_TEXT.replace('k1="0.03"', 'k1="0.05"', 1)
    with pytest.raises(ModelError, match="same k1 and k2"):
        load_marionette_parameters(_write(tmp_path, text))


def test_non_positive_rest_length_is_refused(tmp_path):
    text = SDF_TEXT.replace('rest_length="0.3"', 'rest_length="-0.3"', 1)
    with pytest.raises(ModelError, match="positive"):
        load_marionette_parameters(_write(tmp_path, text))
