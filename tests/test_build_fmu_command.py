"""`towcable build-fmu --fmi 3` builds the FMI 3.0 FMU beside the 2.0 one, validated; another
version is refused by the option's name."""

import zipfile

import pytest
from fmpy import read_model_description

from towcable.cli import main


@pytest.mark.slow
def test_build_fmu_builds_the_fmi_version_asked_for(tmp_path, capsys):
    for version in (2, 3):
        out = tmp_path / f"cable_fmi{version}.fmu"
        assert main(["build-fmu", "--links", "2", "--fmi", str(version), "--out", str(out)]) == 0
        assert f"FMI {version}.0 FMU for 2 links" in capsys.readouterr().out
        assert read_model_description(str(out)).fmiVersion == f"{version}.0"
        assert ("sources/buildDescription.xml" in zipfile.ZipFile(out).namelist()) == (version == 3)


def test_an_fmi_version_other_than_2_or_3_is_refused_by_name(capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["build-fmu", "--fmi", "4"])
    assert stopped.value.code == 2
    assert "argument --fmi: invalid choice: 4 (choose from 2, 3)" in capsys.readouterr().err
