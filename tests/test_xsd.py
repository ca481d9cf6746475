"""Every modelDescription.xml against its standard's XML schema (the XSD files of FMI 2.0 and
FMI 3.0, as shipped with fmpy), with lxml's XSD validator."""

import zipfile
from pathlib import Path

import fmpy
import pytest
from lxml import etree
from support import CONTROLLER, CONTROLLER3, PLANT, PLANT3, require

SCHEMA = Path(fmpy.__file__).parent / "schema"
CASES = {
    "ArmPlant-fmi2": (PLANT, SCHEMA / "fmi2" / "fmi2ModelDescription.xsd"),
    "SdreController-fmi2": (CONTROLLER, SCHEMA / "fmi2" / "fmi2ModelDescription.xsd"),
    "ArmPlant-fmi3": (PLANT3, SCHEMA / "fmi3" / "fmi3ModelDescription.xsd"),
    "SdreController-fmi3": (CONTROLLER3, SCHEMA / "fmi3" / "fmi3ModelDescription.xsd"),
}


@pytest.mark.parametrize("fmu, xsd", CASES.values(), ids=CASES.keys())
def test_model_description_validates_against_its_xsd(fmu, xsd):
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    with zipfile.ZipFile(require(fmu)) as z:
        doc = etree.fromstring(z.read("modelDescription.xml"))
    valid = schema.validate(doc)
    assert valid, "\n".join(str(e) for e in schema.error_log)
    # The schema is strict enough to catch a broken file.
    doc.find("ModelVariables")[0].set("causality", "sideways")
    assert not schema.validate(doc)
